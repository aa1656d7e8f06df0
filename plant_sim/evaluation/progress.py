"""Progress of a batch of jobs on stderr: jobs done, rate, ETA (issue 15).

In a terminal a tqdm bar; in a log (CI, `make report > log`) whole lines in tqdm's format, one per
LOG_EVERY_S seconds or per tenth of the batch, whichever comes first, and one at the end; no
carriage returns. Jobs read back from the store count as done but not into the rate, so a resumed
run's ETA is that of the work left.
"""
from __future__ import annotations

import sys
import time

from tqdm import tqdm

LOG_EVERY_S = 60.0
LOG_STEPS = 10


class Progress:
    def __init__(self, label: str, total: int, done: int = 0, quiet: bool = False, stream=None):
        self.label, self.total, self.quiet = label, total, quiet
        self.stream = stream or sys.stderr
        self.n = self.start = done
        self.t0 = self.t_line = time.perf_counter()
        self.bar = None
        if quiet:
            return
        if self.stream.isatty():
            self.bar = tqdm(total=total, initial=done, desc=label, file=self.stream, unit="job",
                            dynamic_ncols=True, smoothing=0.05)
        else:
            self._line()

    def _line(self) -> None:
        el = time.perf_counter() - self.t0
        self.stream.write(tqdm.format_meter(self.n, self.total, el, prefix=self.label, unit="job",
                                            initial=self.start, ascii=True, ncols=100) + "\n")
        self.stream.flush()
        self.t_line = time.perf_counter()

    def tick(self, k: int = 1) -> None:
        before, self.n = self.n, self.n + k
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.update(k)
            if self.n >= self.total:
                self.bar.close()
            return
        step = max(1, self.total // LOG_STEPS)
        if (self.n >= self.total or self.n // step != before // step
                or time.perf_counter() - self.t_line >= LOG_EVERY_S):
            self._line()

    def close(self) -> None:
        if self.bar is not None and self.n < self.total:
            self.bar.close()
