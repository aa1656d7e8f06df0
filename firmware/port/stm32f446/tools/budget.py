#!/usr/bin/env python3
"""Flash / RAM budgets of the STM32F446 image, from the ELF and the linker map.

  flash  = .isr_vector + .text + .ARM.exidx + .data (load image)          <= --flash-max
  RAM    = .data + .bss + .stack (the reserved main stack)                <= --ram-max
  core   = flash bytes of input sections from objects under --core-dirs (core + generated)
           plus the library members pulled in only for them (libgcc 64-bit division ...)
                                                                           <= --core-flash-max
"""
import argparse
import re
import subprocess
import sys
from pathlib import Path

FLASH_OUT = (".isr_vector", ".text", ".ARM.exidx", ".ARM.extab", ".rodata")


def sections(elf):
    out = subprocess.run(["arm-none-eabi-size", "-A", "-d", elf], check=True,
                         capture_output=True, text=True).stdout
    sec = {}
    for line in out.splitlines():
        p = line.split()
        if len(p) == 3 and p[0].startswith("."):
            sec[p[0]] = int(p[1])
    return sec


def map_contrib(mapfile):
    """(output section, input object, size) for every input section placed in the image."""
    text = Path(mapfile).read_text()
    body = text.split("Linker script and memory map", 1)[1]
    out_sec, rows = None, []
    lines = body.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        m = re.match(r"^(\.[\w.]+)\s+0x[0-9a-f]+\s+0x[0-9a-f]+", line)
        if m and not line.startswith(" "):
            out_sec = m.group(1)
        elif re.match(r"^(\.[\w.]+)\s*$", line) and not line.startswith(" "):
            out_sec = line.strip()
        m = re.match(r"^ (\S+)\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+)", line)
        if not m:
            m2 = re.match(r"^ (\S+)\s*$", line)
            if m2 and i + 1 < len(lines):
                m3 = re.match(r"^\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+)", lines[i + 1])
                if m3:
                    rows.append((out_sec, m2.group(1), m3.group(3), int(m3.group(2), 16)))
                    i += 2
                    continue
        else:
            rows.append((out_sec, m.group(1), m.group(4), int(m.group(3), 16)))
        i += 1
    members = {}
    arch = text.split("Archive member included to satisfy reference by file (symbol)", 1)
    if len(arch) == 2:
        block = arch[1].split("\n\n", 2)[1] if "\n\n" in arch[1] else arch[1]
        cur = None
        for line in block.splitlines():
            if line and not line.startswith(" "):
                cur = line.strip()
            elif cur and line.strip():
                members.setdefault(cur, set()).add(line.strip().split(" (")[0])
    return rows, members


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--elf", required=True)
    ap.add_argument("--map", required=True)
    ap.add_argument("--core-dirs", nargs="+", required=True)
    ap.add_argument("--flash-max", type=int, required=True)
    ap.add_argument("--ram-max", type=int, required=True)
    ap.add_argument("--core-flash-max", type=int, required=True)
    ap.add_argument("--report")
    a = ap.parse_args()

    sec = sections(a.elf)
    flash = sum(v for k, v in sec.items() if k in FLASH_OUT) + sec.get(".data", 0)
    ram = sec.get(".data", 0) + sec.get(".bss", 0) + sec.get(".stack", 0)
    rows, members = map_contrib(a.map)
    core_dirs = [str(Path(d).resolve()) for d in a.core_dirs]

    def is_core(obj):
        return any(obj.startswith(d + "/") for d in core_dirs)

    # library members needed only by core objects (transitively)
    core_libs = set()
    changed = True
    while changed:
        changed = False
        for mem, users in members.items():
            if mem not in core_libs and users and all(is_core(u) or u in core_libs for u in users):
                core_libs.add(mem)
                changed = True
    core_bytes, lib_bytes, per_obj = 0, 0, {}
    for out_sec, _in, obj, size in rows:
        if out_sec not in FLASH_OUT and out_sec != ".data":
            continue
        if is_core(obj):
            core_bytes += size
            per_obj[Path(obj).name] = per_obj.get(Path(obj).name, 0) + size
        elif obj in core_libs:
            lib_bytes += size
            per_obj[obj.rsplit("/", 1)[-1]] = per_obj.get(obj.rsplit("/", 1)[-1], 0) + size
    core_total = core_bytes + lib_bytes
    lines = [
        f"flash  {flash:6d} B  (limit {a.flash_max})  = " +
        " + ".join(f"{k} {sec[k]}" for k in list(FLASH_OUT) + [".data"] if k in sec),
        f"RAM    {ram:6d} B  (limit {a.ram_max})  = .data {sec.get('.data', 0)} + .bss {sec.get('.bss', 0)}"
        f" + .stack {sec.get('.stack', 0)} (reserved)",
        f"core   {core_total:6d} B  (limit {a.core_flash_max})  = core+generated objects {core_bytes}"
        f" + libgcc/libc members they alone pull in {lib_bytes}",
        "core per object: " + ", ".join(f"{k} {v}" for k, v in sorted(per_obj.items())),
    ]
    ok = flash <= a.flash_max and ram <= a.ram_max and core_total <= a.core_flash_max
    lines.append("budget: " + ("OK" if ok else "EXCEEDED"))
    text = "\n".join(lines)
    print(text)
    if a.report:
        Path(a.report).write_text(text + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
