"""What the project's command lines share: one-line errors and progress that reads well both in a
terminal and in a CI log.

- `ArgumentParser`: argparse whose usage errors are one line (`prog: error: ...; see prog --help`),
  exit 2, as for a bad value the library rejects (`fail`).
- `USER_ERRORS`: the typed errors library code raises for a bad argument or input (a parameter set,
  a road spec, a trace file, an adapter, a rig that cannot run); a CLI turns them into one line.
- `progress`: tqdm on a terminal; elsewhere (a CI log, a file) plain lines, one every `every_s`
  seconds and one at the end, with no carriage return.
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import NoReturn, TextIO

from tqdm import tqdm

from plant_sim.bus.trace import TraceError
from plant_sim.physics.params import ParamsError
from plant_sim.physics.roads import RoadError

USER_ERRORS: tuple[type[Exception], ...] = (ParamsError, RoadError, TraceError, OSError)


class ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}; see {self.prog} --help\n")


def fail(prog: str, error: object, code: int = 2) -> int:
    """Print `prog: error: <error>` as one line on stderr; returns the exit code."""
    text = " ".join(str(error).split())
    print(f"{prog}: error: {text}", file=sys.stderr, flush=True)
    return code


class _LineProgress:
    """tqdm's update/close for a stream that is not a terminal: whole lines, no \\r."""

    def __init__(self, total: int, desc: str, file: TextIO, every_s: float) -> None:
        self.total, self.desc, self.file, self.every_s = total, desc, file, every_s
        self.n = 0
        self.t0 = self.t_last = time.perf_counter()

    def update(self, n: int = 1) -> None:
        self.n += n
        now = time.perf_counter()
        if now - self.t_last >= self.every_s and self.n < self.total:
            self.t_last = now
            self._line(now)

    def _line(self, now: float) -> None:
        pct = 100.0 * self.n / self.total if self.total else 100.0
        print(f"  {self.desc}: {pct:5.1f} % ({self.n}/{self.total}) {now - self.t0:6.1f} s",
              file=self.file, flush=True)

    def close(self) -> None:
        self._line(time.perf_counter())

    def __enter__(self) -> "_LineProgress":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress(total: int, desc: str, enabled: bool = True, file: TextIO | None = None,
             every_s: float = 5.0) -> tqdm | _LineProgress:
    """A progress bar of `total` steps: `.update(n)`, `.close()` (or a with block)."""
    file = sys.stderr if file is None else file
    if file.isatty():
        return tqdm(total=total, desc=f"  {desc}", file=file, disable=not enabled, leave=True,
                    unit="step", unit_scale=True, dynamic_ncols=True)
    return _LineProgress(total, desc, file, every_s) if enabled else tqdm(total=total, disable=True)
