"""Progress of a batch of jobs on stderr: jobs done, rate, ETA.

In a terminal a tqdm bar; in a log (CI, `make report > log`) whole lines in tqdm's format, one per
LOG_EVERY_S seconds or per tenth of the batch, whichever comes first, and one at the end; no
carriage returns. The clock starts at the batch's first finished job (the batches of a run are
queued together, and a batch may wait behind another before its first job runs), and jobs read
back from the store count as done but not into the rate: the ETA is that of the work left.
"""
from __future__ import annotations

import sys
import time
from typing import TextIO

from tqdm import tqdm

LOG_EVERY_S = 60.0
LOG_STEPS = 10


class Progress:
    def __init__(self, label: str, total: int, done: int = 0, quiet: bool = False,
                 stream: TextIO | None = None) -> None:
        self.label, self.total, self.quiet = label, total, quiet
        self.stream = stream or sys.stderr
        self.n = self.start = done
        self.t0 = self.t_line = 0.0              # set by the first finished job (tick)
        self.started = False
        self.bar: tqdm | None = None
        if not quiet and done:
            self.stream.write(f"{label}: {done}/{total} from the store\n")
            self.stream.flush()

    def _line(self) -> None:
        now = time.perf_counter()
        self.stream.write(tqdm.format_meter(self.n, self.total, now - self.t0, prefix=self.label, unit="job",
                                            initial=self.start, ascii=True, ncols=100) + "\n")
        self.stream.flush()
        self.t_line = now

    def tick(self, k: int = 1) -> None:
        before, self.n = self.n, self.n + k
        if self.quiet:
            return
        if not self.started:                     # the first finished job: the clock starts here
            self.started = True
            self.t0 = self.t_line = time.perf_counter()
            self.start = self.n
            if self.stream.isatty():
                self.bar = tqdm(total=self.total, initial=self.n, desc=self.label, file=self.stream,
                                unit="job", dynamic_ncols=True, smoothing=0.05)
        if self.bar is not None:
            self.bar.update(0 if self.n == self.start else k)
            if self.n >= self.total:
                self.bar.close()
            return
        step = max(1, self.total // LOG_STEPS)
        if (self.n == self.start or self.n >= self.total or self.n // step != before // step
                or time.perf_counter() - self.t_line >= LOG_EVERY_S):
            self._line()

    def close(self) -> None:
        if self.bar is not None and self.n < self.total:
            self.bar.close()
