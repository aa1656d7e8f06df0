"""The console of the README's commands: every bad argument is one line naming the bad value and
the valid ones (no traceback), `make help` lists every target users run, progress in a log has no
carriage returns."""
from __future__ import annotations

import io
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from plant_sim import console
from plant_sim.paths import ROOT

# make, never remaking the setup stamp: these tests run after `make setup` and must not start it
# (apt-get, pip) when requirements.txt is newer than the stamp
MAKE = shutil.which("make") or "make"
NO_SETUP = ["-o", str(ROOT / ".venv" / ".setup-done")]
MAKEFILES = [ROOT / "Makefile", *sorted((ROOT / "mk").glob("*.mk"))]


def run(argv: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, timeout=300,
                          env={**os.environ, **(env or {})})


def one_line_error(r: subprocess.CompletedProcess, code: int, *words: str) -> str:
    assert "Traceback" not in r.stderr + r.stdout
    assert r.returncode == code, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


PY = [sys.executable, "-m"]


@pytest.mark.parametrize("argv, words", [
    (PY + ["plant_sim.sim", "--params", "foo"], ["'foo'", "authority", "low_leak", "seed"]),
    (PY + ["plant_sim.sim", "--road", "bogus"], ["'bogus'", "iso8608", "bump", "pothole"]),
    (PY + ["plant_sim.sim", "--road", "iso8608:Z:20:10:1"], ["'Z'", "'A'", "'E'"]),
    (PY + ["plant_sim.sim", "--no-such-option"], ["--no-such-option", "--help"]),
    (PY + ["plant_sim.cli", "sim", "--params", "foo"], ["'foo'", "seed"]),
    (PY + ["plant_sim.cli", "trace", "build/none/trace.log"], ["build/none/trace.log"]),
    (PY + ["plant_sim.bus.trace_cli", "/nonexistent/trace.asc"], ["/nonexistent/trace.asc"]),
    (PY + ["plant_sim.hil.rig", "--road", "bogus"], ["'bogus'", "iso8608"]),
    (PY + ["plant_sim.hil.rig", "--params", "foo"], ["'foo'", "seed"]),
    (PY + ["plant_sim.hil.rig", "--faults", "zap:1:2"], ["'zap'", "burst", "kill_ecu"]),
    (PY + ["plant_sim.hil.rig", "--interface", "pcan", "--channel", "PCAN_USBBUS1"], ["pcan", "SocketCAN"]),
    (PY + ["plant_sim.hil.rig", "--analyse", "/nonexistent/run"], ["/nonexistent/run"]),
    (PY + ["plant_sim.hil.rig", "--channel", "nosuchcan7"], ["'nosuchcan7'", "ip link set nosuchcan7 type can bitrate 1000000"]),
    (PY + ["plant_sim.hil.node", "--interface", "pcann"], ["'pcann'", "pcan", "virtual"]),
    (PY + ["plant_sim.hil.node", "--road", "bogus"], ["'bogus'", "iso8608"]),
    (PY + ["plant_sim.hil.node", "--interface", "virtual", "--params", "foo"], ["'foo'", "seed"]),
    (PY + ["plant_sim.cli", "vectors", "--params", "foo"], ["plant-sim vectors", "'foo'", "seed"]),
    (PY + ["plant_sim.cli", "pi", "--params", "foo"], ["plant-sim pi", "'foo'", "seed"]),
    (PY + ["plant_sim.cli", "report", "--ci", "--store", "/proc/nope"], ["plant-sim report", "/proc/nope"]),
] + [(PY + ["plant_sim.cli", cmd, "--no-such-option"], [f"plant-sim {cmd}", "--no-such-option", "--help"])
     for cmd in ("weights", "bench", "sizing", "design", "trace", "vectors", "pi", "report")])
def test_bad_arguments_are_one_line(argv: list[str], words: list[str]) -> None:
    one_line_error(run(argv), 2, *words)


@pytest.mark.parametrize("goal", ["sim", "firmware", "hil", "sizing", "help"])
def test_make_with_a_bad_parameter_set_is_one_line(goal: str) -> None:
    one_line_error(run([MAKE, *NO_SETUP, "--no-print-directory", goal, "PARAMS=foo"]), 2,
                   "PARAMS=foo", "authority low_leak seed")


def test_make_sim_with_a_bad_road_names_it_without_a_traceback() -> None:
    r = run([MAKE, *NO_SETUP, "--no-print-directory", "sim", "ROAD=bogus"])
    assert r.returncode == 2 and "Traceback" not in r.stderr + r.stdout
    assert "plant-sim sim: error: unknown road kind 'bogus'" in r.stderr


def test_make_hil_trace_on_a_missing_file_names_it_without_a_traceback() -> None:
    r = run([MAKE, *NO_SETUP, "--no-print-directory", "hil-trace", "TRACE=/nonexistent/trace.log"])
    assert r.returncode == 2 and "Traceback" not in r.stderr + r.stdout
    assert "plant-sim trace: error: cannot read '/nonexistent/trace.log'" in r.stderr


@pytest.mark.parametrize("flasher, tool, package", [("st-flash", "st-flash", "stlink-tools"),
                                                     ("openocd", "openocd", "openocd")])
def test_make_flash_without_the_tool_is_one_line(tmp_path: Path, flasher: str, tool: str,
                                                 package: str) -> None:
    # a PATH without any flasher: only a python3 (the interpreter itself, not a launcher script)
    (tmp_path / "python3").symlink_to(os.path.realpath(sys.executable))
    r = run([MAKE, *NO_SETUP, "--no-print-directory", "flash", f"FLASHER={flasher}"], env={"PATH": str(tmp_path)})
    one_line_error(r, 2, f"{tool} not found", f"apt-get install {package}")


def test_make_flash_with_an_unknown_flasher_lists_the_valid_ones() -> None:
    one_line_error(run([MAKE, *NO_SETUP, "--no-print-directory", "flash", "FLASHER=jlink"]), 2,
                   "'jlink'", "st-flash", "openocd")


def phony_targets() -> set[str]:
    text = "".join(f.read_text() for f in MAKEFILES)
    phony = {t for line in re.findall(r"^\.PHONY:(.*)$", text, re.M) for t in line.split()}
    return {t for t in phony if re.search(rf"^{re.escape(t)}\s*:", text, re.M)}   # with a rule


def test_make_help_lists_every_target_and_nothing_else() -> None:
    r = run([MAKE, *NO_SETUP, "--no-print-directory", "help"])
    assert r.returncode == 0 and r.stderr == ""
    listed = set()
    for line in r.stdout.splitlines():
        if not line.startswith("  "):
            assert re.fullmatch(r"[a-zA-Z][a-zA-Z ]*", line), f"stray line {line!r}"
            continue
        assert line.startswith("  make "), f"stray line {line!r}"
        listed |= set(re.findall(r"(?:^  make |;  make )([a-z][\w-]*)", line))
    missing = phony_targets() - listed - {"help"}
    assert not missing, f"make help does not list {sorted(missing)}"
    assert listed <= phony_targets(), f"make help lists what is no target: {sorted(listed - phony_targets())}"


def test_progress_in_a_log_is_whole_lines() -> None:
    log = io.StringIO()
    bar = console.progress(1000, "tdc", file=log, every_s=0.0)
    for _ in range(10):
        bar.update(100)
    bar.close()
    text = log.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert lines[-1].startswith("  tdc: 100.0 % (1000/1000)") and len(lines) == 10


def test_make_sim_progress_in_a_log_has_no_carriage_return(tmp_path: Path) -> None:
    r = run(PY + ["plant_sim.sim", "--road", "iso8608:C:20:0.5:1", "--no-plots", "--out", str(tmp_path)])
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr and "100.0 %" in r.stderr
