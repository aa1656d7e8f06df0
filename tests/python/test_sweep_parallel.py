"""The evaluation on Dask: the same results serially and on two workers, case by case,
and a sweep killed halfway resumes with only the jobs in flight computed again.

Each run is the real CLI (`python -m plant_sim.evaluation --ci`) in a subprocess with its own
store, so nothing is shared between the runs but the built core libraries."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from plant_sim.paths import ROOT

# What legitimately differs between two runs of the same evaluation.
RUN_KEYS = ("runtime_s", "execution", "git", "figures")
KILL_AT = 0.5          # kill when this share of the run's jobs is in the store
KILL_TIMEOUT_S = 600.0


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")


def _cmd(out, *args):
    return [sys.executable, "-m", "plant_sim.evaluation", "--ci", "--no-figures", "--quiet",
            "--out", str(out), *args]


def _run(out, *args):
    subprocess.run(_cmd(out, *args), cwd=ROOT, env=_env(), check=True, stdout=subprocess.DEVNULL)
    return json.loads((out / "results.json").read_text())


def _comparable(res):
    return {k: v for k, v in res.items() if k not in RUN_KEYS}


def _stored(store):
    return {p: p.stat().st_mtime_ns for p in store.glob("*/*.pkl")}


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("serial"), "--serial")


def test_two_workers_give_the_serial_results_case_by_case(serial, tmp_path):
    par = _run(tmp_path, "--workers", "2")
    assert par["execution"]["runner"].startswith("Dask LocalCluster, 2 workers")
    assert par["execution"]["jobs_loaded"] == 0
    assert par["execution"]["jobs_computed"] == serial["execution"]["jobs_computed"]
    for pset in serial["sets"]:
        a, b = serial["sets"][pset]["sweep"]["cases"], par["sets"][pset]["sweep"]["cases"]
        assert len(a) == len(b) == serial["options"]["cases"]
        for ca, cb in zip(a, b):
            assert ca == cb, (pset, ca["case"]["index"])
    assert _comparable(par) == _comparable(serial)


def test_a_killed_sweep_resumes_computing_only_what_was_not_stored(serial, tmp_path):
    store = tmp_path / "store"
    cmd = _cmd(tmp_path, "--workers", "2", "--sets", "seed", "--store", str(store))
    total = serial["execution"]["jobs_by_set"]["seed"]["computed"]      # the seed set's jobs
    pr = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, start_new_session=True)
    t0 = time.monotonic()
    try:
        while len(_stored(store)) < KILL_AT * total:
            assert pr.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() - t0 < KILL_TIMEOUT_S
            time.sleep(0.05)
    finally:
        os.killpg(pr.pid, signal.SIGKILL)       # the client and its LocalCluster workers
        pr.wait()
    before = _stored(store)
    assert KILL_AT * total <= len(before) < total
    res = _run(tmp_path, "--workers", "2", "--sets", "seed", "--store", str(store))
    ex = res["execution"]
    assert ex["jobs_loaded"] == len(before)                 # every finished job read back ...
    assert ex["jobs_computed"] == total - len(before)       # ... and only the rest driven
    after = _stored(store)
    assert all(after[p] == t for p, t in before.items())    # no stored result written again
    assert len(after) == total
    assert res["sets"]["seed"] == serial["sets"]["seed"]    # equal to the uninterrupted run

