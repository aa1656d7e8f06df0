"""The evaluation's result store: one file per job, written the moment the job finishes.

A job (one sweep case, one road drive, one PI candidate, one boundary probe) is keyed by the
SHA-256 of everything its result depends on:
  * its kind and its arguments (the case's drawn values, the road, the loop, the gains, durations);
  * the code hash: the package's Python sources and data that drives and metrics read (every
    plant_sim/**/*.py and *.toml, and the DBC), except the modules that only draw the box, schedule,
    store or render (ORCHESTRATION below) and the parameter sets (per set, next item);
  * per parameter set it touches: that set's TOML and the SHA-256 of every fixed-point core library
    (build/fxcore/<variant>/libfxcore.so) the job may load.
So a killed run resumes with every finished job read back; a changed core or parameter set
invalidates the jobs of that set only; a changed box re-runs only the cases whose drawn values
changed, and more cases re-use the ones already there.

Files: <dir>/<key[:2]>/<key>.pkl (pickle of the job's result), written to a temporary name and
renamed, so a kill never leaves half a file under a key.
"""
from __future__ import annotations

import hashlib
import json
import os
import pickle
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from plant_sim.paths import DBC_PATH, PARAMS_DIR, ROOT

PACKAGE = ROOT / "plant_sim"
# Modules that decide which jobs run and what is done with their results, never a result itself.
ORCHESTRATION = frozenset({
    "plant_sim/evaluation/box.py", "plant_sim/evaluation/run.py", "plant_sim/evaluation/report.py",
    "plant_sim/evaluation/stats.py", "plant_sim/evaluation/store.py",
    "plant_sim/evaluation/cluster.py", "plant_sim/evaluation/progress.py",
    "plant_sim/evaluation/bench.py", "plant_sim/evaluation/pi_tuning.py", "plant_sim/evaluation/__main__.py",
    "plant_sim/evaluation/__init__.py",
})


class StoreError(RuntimeError):
    """The store directory is unusable (named path)."""


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def code_hash(root: Path = ROOT) -> str:
    """SHA-256 of the sources and data the drives read (module docstring), path by path, in the
    checkout at `root`."""
    h = hashlib.sha256()
    package, params = root / PACKAGE.relative_to(ROOT), root / PARAMS_DIR.relative_to(ROOT)
    files = sorted(p for ext in ("*.py", "*.toml") for p in package.rglob(ext))
    for p in files + [root / DBC_PATH.relative_to(ROOT)]:
        rel = p.relative_to(root).as_posix()
        if rel in ORCHESTRATION or p.parent == params:
            continue
        h.update(rel.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def set_hash(pset: str, libs: dict[str, bytes]) -> str:
    """SHA-256 of a parameter set's TOML and of the core libraries of its variants (`libs`:
    variant name -> library bytes, the variants '<pset>' and '<pset>--<tag>')."""
    h = hashlib.sha256((PARAMS_DIR / f"{pset}.toml").read_bytes())
    for name in sorted(v for v in libs if v == pset or v.startswith(f"{pset}--")):
        h.update(name.encode() + b"\0" + _sha(libs[name]).encode())
    return h.hexdigest()


@dataclass(frozen=True)
class Job:
    """One unit of independent work: `fn(*args)` of plant_sim.evaluation.jobs, keyed by `key`."""
    fn: Callable[..., Any]
    args: tuple[Any, ...]
    key: str


def job_key(kind: str, args: object, salt: str) -> str:
    """Key of a job: its kind, its arguments (JSON, sorted keys) and the salt (code + set hashes)."""
    text = json.dumps([kind, args, salt], sort_keys=True, default=repr)
    return _sha(text.encode())


class Store:
    """Finished jobs on disk, one pickle per key (module docstring)."""

    def __init__(self, root: Path):
        self.root = Path(root)
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise StoreError(f"store {self.root}: cannot create it ({e.strerror})") from None

    def _path(self, key: str) -> Path:
        return self.root / key[:2] / f"{key}.pkl"

    def __contains__(self, key: str) -> bool:
        return self._path(key).exists()

    def get(self, key: str) -> Any:
        with self._path(key).open("rb") as f:
            return pickle.load(f)

    def put(self, key: str, value: object) -> None:
        path = self._path(key)
        path.parent.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
        with os.fdopen(fd, "wb") as f:
            pickle.dump(value, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)

    def __len__(self) -> int:
        return sum(1 for _ in self.root.glob("*/*.pkl"))
