"""The DBC owns the bus: no frame ID or fault flag is written by hand outside dbc/ and
firmware/generated.

Hand-written code names frames (SUSPENSION_*_FRAME_ID in C, the codec's or the DBC's message
objects in Python); a hexadecimal literal equal to a DBC frame ID anywhere else is a second owner
of that fact. The scanner is itself tested: a planted literal must be found (a check that cannot
fail proves nothing)."""
from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import cantools

from plant_sim.bus.flags import FLAGS, Flag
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


def scanned_lines(root: Path, globs: tuple[str, ...]) -> Iterator[tuple[str, str]]:
    """("path:line", text) of every line of the scanned hand-written files (tests excluded)."""
    for glob in globs:
        for path in sorted(root.glob(glob)):
            if "tests" in path.relative_to(root).parts:
                continue
            for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                yield f"{path.relative_to(root)}:{n}", line


def findings(root: Path, pattern: re.Pattern[str]) -> list[str]:
    return [f"{where}: {line.strip()}" for where, line in scanned_lines(root, SCANNED) if pattern.search(line)]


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


# Fault flags: their names live in the DBC (ST_Flt* signals) and the code generated from it; the
# docs and hand-written code name a flag, never its position. Docs are scanned too.
FLAG_SCANNED = SCANNED + ("docs/**/*.md", "README.md")


def flag_findings(root: Path, flags: tuple[Flag, ...]) -> list[str]:
    """Lines that define a fault flag by hand: a `#define ECU_FAULT_*`, or a flag's name beside its
    mask in hex (0x0040), `bit <n>` or a table cell `| <n> |` with its position."""
    define = re.compile(r"#\s*define\s+ECU_FAULT_\w+")
    named = [(re.compile(rf"\b{f.name}\b"),
              re.compile(rf"\b0x0*{f.mask:x}u?\b|\bbit\s+{f.bit}\b|\|\s*{f.bit}\s*\|", re.IGNORECASE))
             for f in flags]
    return [f"{where}: {line.strip()}" for where, line in scanned_lines(root, FLAG_SCANNED)
            if define.search(line) or any(a.search(line) and b.search(line) for a, b in named)]


def test_no_fault_flag_defined_by_hand_outside_the_dbc() -> None:
    found = flag_findings(ROOT, FLAGS)
    assert not found, "fault flags restated by hand (name the flag; plant_sim.bus.flags / ECU_FAULT_*):\n" + "\n".join(found)


def test_the_flag_guard_finds_planted_definitions(tmp_path: Path) -> None:
    (tmp_path / "plant_sim" / "bus").mkdir(parents=True)
    (tmp_path / "plant_sim" / "bus" / "x.py").write_text(
        "ok = FLAG['RAMP']\nFLAG = dict(CHS_TIMEOUT=0x0001, RAMP=0x2000)\n")
    (tmp_path / "firmware" / "core").mkdir(parents=True)
    (tmp_path / "firmware" / "core" / "y.h").write_text(
        "x |= ECU_FAULT_CRC;\n#define ECU_FAULT_CRC (0x0008U)\n")
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "z.md").write_text(
        "the DETUNED flag (ST_FltDetuned)\n| 6 | IMPLAUSIBLE | rejected |\nreported as bit 14, DETUNED\n")
    found = flag_findings(tmp_path, FLAGS)
    assert sorted(f.split(":")[0:2] for f in found) == [
        ["docs/z.md", "2"], ["docs/z.md", "3"], ["firmware/core/y.h", "2"], ["plant_sim/bus/x.py", "2"]]


# Value tables (VAL_: ST_State, ST_LoopMode, CMD_StrutActive): a hand-written line quoting two or
# more names of one table is that table restated (read it with plant_sim.dbcfile.value_table).
def value_tables() -> list[tuple[str, ...]]:
    return [tuple(str(v) for v in s.choices.values())
            for m in cantools.database.load_file(str(DBC_PATH)).messages for s in m.signals if s.choices]


def table_findings(root: Path, tables: list[tuple[str, ...]]) -> list[str]:
    quoted = [[re.compile(rf"[\"']{re.escape(name)}[\"']") for name in t] for t in tables]
    return [f"{where}: {line.strip()}" for where, line in scanned_lines(root, SCANNED)
            if any(sum(bool(p.search(line)) for p in t) >= 2 for t in quoted)]


def test_no_value_table_restated_by_hand() -> None:
    found = table_findings(ROOT, value_tables())
    assert not found, "DBC value tables restated by hand (dbcfile.value_table):\n" + "\n".join(found)


def test_the_table_guard_finds_a_planted_table(tmp_path: Path) -> None:
    (tmp_path / "plant_sim" / "hil").mkdir(parents=True)
    (tmp_path / "plant_sim" / "hil" / "x.py").write_text(
        'if state == "ACTIVE":\nSTATES = ("INIT", "ACTIVE", "DEGRADED", "FAILSAFE")\n')
    found = table_findings(tmp_path, value_tables())
    assert [f.split(":")[0:2] for f in found] == [["plant_sim/hil/x.py", "2"]]
