"""The rig's arguments are checked on the host before the microVM boots (issue 14): `rig
--check-args` validates a drive's inputs and exits, and `make hil` / `make hil-faults` run it
before $(VM_RUN), so `make hil HIL_ROAD=bogus` is a one-line error without a boot."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from plant_sim.hil import rig

ROOT = Path(__file__).resolve().parents[2]
VECU = ROOT / "build" / "hil" / "bin" / "seed" / "vecu"


@pytest.fixture(scope="module")
def built_vecu() -> Path:
    """make hil's virtual ECU (built here when missing: make test runs this before test-hil)."""
    if not VECU.exists():
        subprocess.run(["make", "-C", str(ROOT), "-s", "hil-vecu"], check=True, capture_output=True, timeout=300)
    return VECU


@pytest.fixture()
def vecu(tmp_path: Path) -> Path:
    """A stand-in virtual ECU file: --check-args only checks that it exists."""
    p = tmp_path / "vecu"
    p.write_text("")
    return p


def _check(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "plant_sim.hil.rig", "--check-args", *args],
                          capture_output=True, text=True, timeout=60, env=env, cwd=ROOT)


@pytest.mark.parametrize("args, named", [
    (["--road", "bogus"], "'bogus'"),
    (["--duration", "-1"], "--duration -1"),
    (["--faults", "brust:1:1.2"], "'brust'"),
    (["--faults", "drop:9:9.5"], "starts at 9 s"),
    (["--params", "nosuchset"], "nosuchset"),
    (["--interface", "virtual"], "SocketCAN only"),
])
def test_bad_drive_argument_is_one_line(vecu: Path, args: list[str], named: str) -> None:
    r = _check("--vecu", str(vecu), "--duration", "5", *args) if "--duration" not in args \
        else _check("--vecu", str(vecu), *args)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0], r.stderr


def test_missing_vecu_is_named(tmp_path: Path) -> None:
    r = _check("--vecu", str(tmp_path / "none"))
    assert r.returncode != 0 and "not built" in r.stderr and str(tmp_path / "none") in r.stderr


def test_good_arguments_pass_and_start_nothing(vecu: Path) -> None:
    r = _check("--vecu", str(vecu), "--road", rig.DEFAULT_ROAD, "--faults", "burst:1:1.05")
    assert r.returncode == 0 and "arguments OK" in r.stderr, r.stderr


@pytest.mark.parametrize("target, var", [("hil", "HIL_ROAD=bogus"), ("hil-faults", "HIL_ROAD=bogus"),
                                         ("hil", "HIL_ARGS=--duration -1")])
def test_make_hil_checks_before_the_vm(tmp_path: Path, target: str, var: str, built_vecu: Path) -> None:
    """VM_RUN replaced by a command that leaves a mark: a bad argument never reaches it."""
    mark = tmp_path / "vm-ran"
    r = _make(target, var, mark)
    assert r.returncode != 0 and not mark.exists(), r.stdout + r.stderr
    assert "plant-sim rig: error:" in r.stderr and "--check-args" in r.stdout


def test_make_hil_with_good_arguments_reaches_the_vm(tmp_path: Path, built_vecu: Path) -> None:
    mark = tmp_path / "vm-ran"
    r = _make("hil", "HIL_ROAD=iso8608:B:10:1:1", mark)
    assert mark.exists() and "arguments OK" in r.stderr, r.stdout + r.stderr


def _make(target: str, var: str, mark: Path) -> subprocess.CompletedProcess[str]:
    """make TARGET VAR with VM_RUN a command that marks it ran, then fails (nothing boots)."""
    return subprocess.run(["make", "-C", str(ROOT), "-o", str(VECU), target, var, f"VM_RUN=touch {mark}; false"],
                          capture_output=True, text=True, timeout=120)
