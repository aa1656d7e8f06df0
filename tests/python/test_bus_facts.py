"""The DBC owns the bus: no frame ID is written by hand outside dbc/ and firmware/generated.

Hand-written code names frames (SUSPENSION_*_FRAME_ID in C, the codec's or the DBC's message
objects in Python); a hexadecimal literal equal to a DBC frame ID anywhere else is a second owner
of that fact. The scanner is itself tested: a planted literal must be found (a check that cannot
fail proves nothing)."""
from __future__ import annotations

import re
from pathlib import Path

import cantools

from plant_sim.paths import DBC_PATH, ROOT

# Hand-written sources that must not restate a bus fact (tests state the contract on purpose,
# independently of the code under test, and are not scanned).
SCANNED = ("plant_sim/**/*.py", "scripts/*.py", "scripts/*.sh", "firmware/core/*.[ch]",
           "firmware/port/**/*.[ch]", "mk/*.mk", "Makefile")


def frame_ids() -> set[int]:
    return {m.frame_id for m in cantools.database.load_file(str(DBC_PATH)).messages}


def literal_pattern(ids: set[int]) -> re.Pattern[str]:
    """An 11-bit ID as it is written: three hex digits (0x080); IDs above 0xFF at any width
    (0x0101). A one-byte value written 0x80 or 0x0080 is a bit mask, not a frame ID."""
    alts = [f"{i:03x}" for i in sorted(ids)] + [f"0*{i:x}" for i in sorted(ids) if i > 0xFF]
    return re.compile(rf"\b0x(?:{'|'.join(alts)})[ul]*\b", re.IGNORECASE)


def findings(root: Path, pattern: re.Pattern[str]) -> list[str]:
    out = []
    for glob in SCANNED:
        for path in sorted(root.glob(glob)):
            if "tests" in path.relative_to(root).parts:
                continue
            for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                if pattern.search(line):
                    out.append(f"{path.relative_to(root)}:{n}: {line.strip()}")
    return out


def test_no_frame_id_written_by_hand_outside_the_dbc() -> None:
    found = findings(ROOT, literal_pattern(frame_ids()))
    assert not found, "frame IDs restated by hand (name the DBC message instead):\n" + "\n".join(found)


def test_the_guard_finds_a_planted_literal(tmp_path: Path) -> None:
    planted = tmp_path / "plant_sim" / "hil"
    planted.mkdir(parents=True)
    (planted / "x.py").write_text("mask = 0x80\nTICK = 0x7F0  # planted\n")
    (tmp_path / "firmware" / "core").mkdir(parents=True)
    (tmp_path / "firmware" / "core" / "y.c").write_text("static const uint32_t id = 0x080U;\n#define BIT (0x0080U)\n")
    found = findings(tmp_path, literal_pattern(frame_ids()))
    assert sorted(f.split(":")[0:2] for f in found) == [["firmware/core/y.c", "1"], ["plant_sim/hil/x.py", "2"]]
