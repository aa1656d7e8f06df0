"""The STM32 image's provisioned MAC key (firmware/port/stm32f446/tools/key_header.py): the
header's initialiser is the key file's key as vecu --auth-key reads it; a bad file is a one-line
error naming it, and no header is written."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from plant_sim.bus import secoc
from plant_sim.paths import ROOT

TOOL = ROOT / "firmware" / "port" / "stm32f446" / "tools" / "key_header.py"
RIG_KEY = ROOT / "plant_sim" / "hil" / "secoc_test.key"


def run(key: Path, header: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, str(TOOL), "--key", str(key), "--header", str(header)],
                          capture_output=True, text=True, env=env, check=False)


def test_header_holds_the_rig_key(tmp_path: Path) -> None:
    out = tmp_path / "secoc_key.h"
    r = run(RIG_KEY, out)
    assert r.returncode == 0, r.stderr
    m = re.search(r"#define SECOC_KEY_INIT \{ ([^}]*) \}", out.read_text())
    assert m is not None
    got = bytes(int(v.rstrip("U"), 16) for v in m.group(1).split(", "))
    assert got == secoc.load_key(RIG_KEY)


def test_bad_key_file_is_one_line_error(tmp_path: Path) -> None:
    bad = tmp_path / "short.key"
    bad.write_text("# a comment\n3a915c07\n")
    out = tmp_path / "secoc_key.h"
    r = run(bad, out)
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "short.key" in r.stderr and "16 hex digits" in r.stderr
    assert not out.exists()
