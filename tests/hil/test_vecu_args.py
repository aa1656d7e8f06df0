"""The virtual ECU's command line: every number it parses is checked, a bad one is a one-line error
naming the option and the accepted range, with exit status 2 before any socket is opened."""
import subprocess

import pytest

from conftest import vecu_path

BAD = [
    (["--duration", "abc"], "--duration abc"),
    (["--duration", "-1"], "--duration -1"),
    (["--duration", "inf"], "--duration inf"),
    (["--grace-us", "abc"], "--grace-us abc"),
    (["--grace-us", "901"], "--grace-us 901"),
    (["--rt-prio", "-1"], "--rt-prio -1"),
    (["--rt-prio", "5x"], "--rt-prio 5x"),
    (["--mode", "pid"], "--mode pid"),
    (["--iface", "x" * 16], "--iface " + "x" * 16),
    (["stray"], "unexpected argument stray"),
]


@pytest.mark.parametrize("args,named", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_argument_is_a_one_line_error(args, named):
    r = subprocess.run([vecu_path(), *args], capture_output=True, text=True, timeout=10)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0], r.stderr


def test_help_exits_zero():
    r = subprocess.run([vecu_path(), "--help"], capture_output=True, text=True, timeout=10)
    assert r.returncode == 0


def test_unwritable_stats_is_an_error_before_the_run(tmp_path):
    path = tmp_path / "no-such-dir" / "stats.json"
    r = subprocess.run([vecu_path(), "--stats", str(path), "-i", "vcan-none"], capture_output=True,
                       text=True, timeout=10)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"--stats {path}" in lines[0], r.stderr
