"""`make flash`'s checks (firmware/port/stm32f446/tools/flash.py) on constructed images and with
stand-in st-flash / st-info / openocd on PATH: a wrong image or a wrong chip is refused in one
line before anything is written; a good one is handed to the flasher with the documented command."""
from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from plant_sim.paths import ROOT

MCU = ROOT / "firmware" / "port" / "stm32f446"
TOOL = MCU / "tools" / "flash.py"
LD = MCU / "stm32f446re.ld"
DEV_ID = "0x421"            # mk/mcu.mk MCU_DEV_ID
ENTRY = 0x080001F1


def image(tmp: Path, sp: int = 0x20000800, reset: int = ENTRY, entry: int = ENTRY, machine: int = 40,
          size: int = 4096, elf_class: int = 1) -> tuple[Path, Path]:
    """A minimal ARM ELF header + the .bin its vector table starts."""
    elf, binary = tmp / "ecu.elf", tmp / "ecu.bin"
    head = b"\x7fELF" + bytes((elf_class, 1, 1)) + bytes(9)
    head += struct.pack("<HHIIIIIHHHHHH", 2, machine, 1, entry, 52, 0, 0x05000200, 52, 32, 0, 40, 0, 0)
    elf.write_bytes(head)
    binary.write_bytes(struct.pack("<II", sp, reset) + bytes(size - 8))
    return elf, binary


def fake_tools(tmp: Path, chip_id: str | None = "0x0421", st_info_rc: int = 0) -> Path:
    """st-flash / openocd that record their arguments; st-info that reports `chip_id`."""
    bindir = tmp / "bin"
    bindir.mkdir()
    for tool in ("st-flash", "openocd"):
        (bindir / tool).write_text(f"#!/bin/sh\necho \"$@\" > {tmp}/{tool}.args\n")
    if chip_id is not None:
        (bindir / "st-info").write_text(f"#!/bin/sh\necho {chip_id}\nexit {st_info_rc}\n")
    for f in bindir.iterdir():
        f.chmod(0o755)
    return bindir


def flash(elf: Path, binary: Path, bindir: Path, flasher: str = "st-flash") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(TOOL), "--flasher", flasher, "--elf", str(elf),
                           "--bin", str(binary), "--ld", str(LD), "--dev-id", DEV_ID],
                          capture_output=True, text=True, env={**os.environ, "PATH": f"{bindir}:/bin:/usr/bin"})


def refused(r: subprocess.CompletedProcess, *words: str) -> None:
    assert r.returncode == 1 and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flash: error: "), r.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_a_good_image_goes_to_st_flash_at_the_flash_origin(tmp_path: Path) -> None:
    elf, binary = image(tmp_path)
    r = flash(elf, binary, fake_tools(tmp_path))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "st-flash.args").read_text().split() == ["--reset", "write", str(binary), "0x08000000"]


def test_openocd_programs_the_elf_after_checking_the_chip(tmp_path: Path) -> None:
    elf, binary = image(tmp_path)
    r = flash(elf, binary, fake_tools(tmp_path), flasher="openocd")
    assert r.returncode == 0, r.stderr
    args = (tmp_path / "openocd.args").read_text()
    assert "-f board/st_nucleo_f4.cfg" in args and f"program {elf} verify reset exit" in args
    assert "0xE0042000" in args and "0x421" in args      # DBGMCU_IDCODE DEV_ID checked first


@pytest.mark.parametrize("kw, words", [
    (dict(sp=0x10000800), ["stack pointer 0x10000800", "not in RAM"]),      # not this MCU's RAM
    (dict(sp=0x20020004), ["stack pointer 0x20020004"]),                    # past RAM's end
    (dict(reset=0x080001F0, entry=0x080001F0), ["not a Thumb address"]),
    (dict(reset=0x00000201, entry=0x00000201), ["entry 0x00000201 outside FLASH"]),
    (dict(entry=0x08000301), ["!= ecu.elf entry", "stale .bin"]),
    (dict(machine=62), ["machine 62, not ARM"]),
    (dict(elf_class=2), ["not a 32-bit little-endian ELF"]),
    (dict(size=600 * 1024), ["do not fit FLASH (524288 bytes)"]),
])
def test_a_wrong_image_is_refused_in_one_line(tmp_path: Path, kw: dict, words: list[str]) -> None:
    elf, binary = image(tmp_path, **kw)
    refused(flash(elf, binary, fake_tools(tmp_path)), *words)
    assert not (tmp_path / "st-flash.args").exists()


def test_a_wrong_chip_is_refused(tmp_path: Path) -> None:
    elf, binary = image(tmp_path)
    refused(flash(elf, binary, fake_tools(tmp_path, chip_id="0x0413")), "chip id 0x413", "0x421")
    assert not (tmp_path / "st-flash.args").exists()


def test_no_probe_is_refused(tmp_path: Path) -> None:
    elf, binary = image(tmp_path)
    refused(flash(elf, binary, fake_tools(tmp_path, chip_id="", st_info_rc=1)), "no ST-LINK probe")


def test_a_missing_image_says_how_to_build_it(tmp_path: Path) -> None:
    refused(flash(tmp_path / "none.elf", tmp_path / "none.bin", fake_tools(tmp_path)),
            "none.elf does not exist", "make firmware")
