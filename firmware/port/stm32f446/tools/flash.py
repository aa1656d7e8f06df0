#!/usr/bin/env python3
"""Flash the ECU image onto the Nucleo-F446RE (`make flash`, `make flash FLASHER=openocd`),
refusing an image or a chip that is not the target.

Before anything is written:
  * the flasher is installed (else one line naming it and its Debian package);
  * the ELF is a 32-bit little-endian ARM executable whose entry point lies in FLASH;
  * the .bin (what st-flash writes at FLASH's origin) fits FLASH, its vector table's initial
    stack pointer lies in RAM (word-aligned, at most RAM's end) and its reset vector is a Thumb
    address inside the image and equal to the ELF's entry (the .bin is that ELF's);
  * st-flash: the chip the probe reports (`st-info --chipid`, DBGMCU_IDCODE.DEV_ID) is --dev-id;
    OpenOCD: the same DEV_ID read from DBGMCU_IDCODE after `init`, before `program`.
FLASH and RAM come from the linker script's MEMORY block (the one owner of the memory map).
Every refusal is one line on stderr, exit 1 (2 for a bad argument).
"""
from __future__ import annotations

import argparse
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

# flasher -> (command, Debian package)
FLASHERS = {"st-flash": ("st-flash", "stlink-tools"), "openocd": ("openocd", "openocd")}
ST_INFO = "st-info"                       # ships with st-flash in stlink-tools
OPENOCD_BOARD = "board/st_nucleo_f4.cfg"
DBGMCU_IDCODE = 0xE0042000                # RM0390 33.6.1; DEV_ID = bits 11:0
DEV_ID_MASK = 0xFFF
PROBE_TIMEOUT_S = 20.0
EM_ARM = 40
_MEMORY = re.compile(r"^\s*(\w+)\s*\([^)]*\)\s*:\s*ORIGIN\s*=\s*(0x[0-9A-Fa-f]+|\d+)\s*,\s*"
                     r"LENGTH\s*=\s*(\d+)\s*([KM]?)", re.M)


class FlashError(Exception):
    """The image, the chip or the tools are not what the target needs; the message says which."""


def memory_map(ld: Path) -> dict[str, tuple[int, int]]:
    """{region: (origin, length)} of the linker script's MEMORY block."""
    scale = {"": 1, "K": 1024, "M": 1024 * 1024}
    regions = {m[1]: (int(m[2], 0), int(m[3]) * scale[m[4]]) for m in _MEMORY.finditer(ld.read_text())}
    for need in ("FLASH", "RAM"):
        if need not in regions:
            raise FlashError(f"{ld}: no {need} region in MEMORY")
    return regions


def elf_entry(elf: Path) -> int:
    """Entry point of a 32-bit little-endian ARM ELF executable."""
    head = elf.read_bytes()[:52]
    if len(head) < 52 or head[:4] != b"\x7fELF":
        raise FlashError(f"{elf}: not an ELF file")
    if head[4] != 1 or head[5] != 1:
        raise FlashError(f"{elf}: not a 32-bit little-endian ELF (class {head[4]}, data {head[5]})")
    e_type, e_machine, _, e_entry = struct.unpack_from("<HHIII", head, 16)[:4]
    if e_machine != EM_ARM:
        raise FlashError(f"{elf}: machine {e_machine}, not ARM ({EM_ARM}): not an image for this MCU")
    return e_entry


def check_image(elf: Path, binary: Path, ld: Path) -> dict[str, int]:
    """Raise FlashError unless elf/bin are an image for the linker script's FLASH and RAM."""
    for f in (elf, binary):
        if not f.is_file():
            raise FlashError(f"{f} does not exist (make firmware builds it)")
    mem = memory_map(ld)
    f0, flen = mem["FLASH"]
    r0, rlen = mem["RAM"]
    entry = elf_entry(elf)
    if not f0 <= (entry & ~1) < f0 + flen:
        raise FlashError(f"{elf}: entry 0x{entry:08X} outside FLASH 0x{f0:08X}+{flen}")
    img = binary.read_bytes()
    if len(img) < 8:
        raise FlashError(f"{binary}: {len(img)} bytes, no vector table")
    if len(img) > flen:
        raise FlashError(f"{binary}: {len(img)} bytes do not fit FLASH ({flen} bytes)")
    sp, reset = struct.unpack_from("<II", img, 0)
    if not (r0 < sp <= r0 + rlen and sp % 4 == 0):
        raise FlashError(f"{binary}: initial stack pointer 0x{sp:08X} not in RAM 0x{r0:08X}+{rlen}: "
                         f"not a vector table for this MCU")
    if not (reset & 1 and f0 <= (reset & ~1) < f0 + len(img)):
        raise FlashError(f"{binary}: reset vector 0x{reset:08X} is not a Thumb address in the image")
    if (reset & ~1) != (entry & ~1):
        raise FlashError(f"{binary}: reset vector 0x{reset:08X} != {elf.name} entry 0x{entry:08X} "
                         f"(stale .bin: make firmware)")
    return dict(flash_origin=f0, size=len(img), sp=sp, reset=reset)


def require_tool(flasher: str) -> str:
    if flasher not in FLASHERS:
        raise FlashError(f"unknown FLASHER {flasher!r}; valid: {', '.join(FLASHERS)}")
    tool, package = FLASHERS[flasher]
    path = shutil.which(tool)
    if path is None:
        other = next(f for f in FLASHERS if f != flasher)
        raise FlashError(f"{tool} not found; install it: sudo apt-get install {package} "
                         f"(or FLASHER={other})")
    return path


def probe_dev_id() -> int | None:
    """DEV_ID of the chip on the ST-LINK (st-info --chipid), None without st-info."""
    st_info = shutil.which(ST_INFO)
    if st_info is None:
        return None
    try:
        r = subprocess.run([st_info, "--chipid"], capture_output=True, text=True,
                           timeout=PROBE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise FlashError(f"{ST_INFO} --chipid did not answer in {PROBE_TIMEOUT_S:g} s") from None
    m = re.search(r"0x[0-9A-Fa-f]+", r.stdout)
    if r.returncode != 0 or m is None:
        last = (r.stderr.strip().splitlines() or r.stdout.strip().splitlines() or ["no output"])[-1]
        raise FlashError(f"no ST-LINK probe with a chip found ({ST_INFO} --chipid: {last})")
    return int(m[0], 16) & DEV_ID_MASK


def command(flasher: str, tool: str, elf: Path, binary: Path, origin: int, dev_id: int) -> list[str]:
    if flasher == "st-flash":
        return [tool, "--reset", "write", str(binary), f"0x{origin:08X}"]
    check = (f"set id [expr {{[mrw 0x{DBGMCU_IDCODE:08X}] & 0x{DEV_ID_MASK:X}}}]; "
             f"if {{$id != 0x{dev_id:03X}}} {{ echo [format {{flash: refusing: the chip's DEV_ID is "
             f"0x%03X, the image is for 0x{dev_id:03X}}} $id]; shutdown error }}")
    return [tool, "-f", OPENOCD_BOARD, "-c", "init", "-c", "reset halt", "-c", check,
            "-c", f"program {elf} verify reset exit"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="flash", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flasher", default="st-flash", help=f"one of {', '.join(FLASHERS)}")
    ap.add_argument("--elf", type=Path, required=True)
    ap.add_argument("--bin", type=Path, required=True)
    ap.add_argument("--ld", type=Path, required=True, help="the image's linker script")
    ap.add_argument("--dev-id", type=lambda s: int(s, 0), required=True,
                    help="DBGMCU_IDCODE.DEV_ID of the target (0x421: STM32F446)")
    ap.add_argument("--check-tool", action="store_true",
                    help="only check that the flasher is installed (prints ok)")
    a = ap.parse_args(argv)
    try:
        tool = require_tool(a.flasher)
        if a.check_tool:
            print("ok")          # what make's parse-time check waits for
            return 0
        img = check_image(a.elf, a.bin, a.ld)
        if a.flasher == "st-flash":
            dev = probe_dev_id()
            if dev is not None and dev != a.dev_id:
                raise FlashError(f"refusing: the probe reports chip id 0x{dev:03X}, the image is for "
                                 f"0x{a.dev_id:03X}")
            if dev is None:
                print(f"flash: {ST_INFO} not found, chip id not probed", file=sys.stderr)
    except FlashError as e:
        print(f"flash: error: {e}", file=sys.stderr)
        return 1
    print(f"flash: {a.bin.name}: {img['size']} B at 0x{img['flash_origin']:08X}, SP 0x{img['sp']:08X}, "
          f"reset 0x{img['reset']:08X}; {a.flasher}", file=sys.stderr, flush=True)
    return subprocess.run(command(a.flasher, tool, a.elf, a.bin, img["flash_origin"], a.dev_id)).returncode


if __name__ == "__main__":
    sys.exit(main())
