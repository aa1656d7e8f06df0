#!/usr/bin/env python3
"""Worst-case stack of the STM32F446 image from -fstack-usage and the call graph.

Inputs: the .su files (GCC -fstack-usage: bytes per function, "static" / "dynamic") and the
.ci files (GCC -fcallgraph-info=su: call edges the compiler knew about) under BUILD_DIR, plus
the linked ELF's disassembly, because calls the back end inserts (libgcc helpers such as
__aeabi_ldivmod, memset) and tail calls appear only there. Library functions have no .su
file: their frame is read from the prologue (push {..} / sub sp, #n / vpush).

Worst case = deepest path from Reset_Handler (main)
           + max over ISRs (exception frame 32 B + 4 B alignment pad + deepest ISR path)
             (all enabled ISRs share one NVIC priority, so they never nest)
           + the fault path (Default_Handler: frame + its path; HardFault_Handler reloads MSP
             with the stack top first, so it never adds to an interrupted stack).
Fails (exit 1) on recursion, an indirect call, a "dynamic" frame, or worst case > --max.
"""
import argparse
import re
import subprocess
import sys
from pathlib import Path

FRAME = 32 + 4  # basic exception frame (FPU off: no extended frame) + STKALIGN padding


def read_su(build):
    su = {}
    dynamic = []
    for f in Path(build).rglob("*.su"):
        for line in f.read_text().splitlines():
            parts = line.split("\t")
            if len(parts) < 3:
                continue
            name = parts[0].rsplit(":", 1)[-1]
            size = int(parts[1])
            if "dynamic" in parts[2] and "bounded" not in parts[2]:
                dynamic.append(f"{parts[0]} ({parts[2]})")
            su[name] = max(su.get(name, 0), size)
    return su, dynamic


def read_ci(build):
    edges = {}
    for f in Path(build).rglob("*.ci"):
        for m in re.finditer(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', f.read_text()):
            src, dst = m.group(1).rsplit(":", 1)[-1], m.group(2).rsplit(":", 1)[-1]
            edges.setdefault(src, set()).add(dst)
    return edges


def disasm(objdump, elf):
    out = subprocess.run([objdump, "-d", "--no-show-raw-insn", elf], check=True,
                         capture_output=True, text=True).stdout
    funcs, cur = {}, None
    for line in out.splitlines():
        m = re.match(r"^([0-9a-f]+) <([^>]+)>:$", line)
        if m:
            cur = m.group(2)
            funcs[cur] = []
            continue
        m = re.match(r"^\s+[0-9a-f]+:\s+(\S+)\s*(.*)$", line)
        if m and cur:
            funcs[cur].append((m.group(1), m.group(2).split("@")[0].strip()))
    return funcs


def prologue_bytes(insns):
    """Upper bound of a function's frame from its code: every stack-decrementing instruction
    anywhere in the body is summed (push, stmdb sp!, vpush, sub sp, str* [sp, #-n]!)."""
    total = 0
    for mnem, ops in insns:
        if mnem.startswith("push") or (mnem.startswith("stmdb") and ops.startswith("sp!")):
            total += 4 * len(re.findall(r"r\d+|lr|ip|fp", ops.split("{", 1)[-1]))
        elif mnem.startswith("vpush"):
            total += 8 * len(re.findall(r"d\d+", ops)) + 4 * len(re.findall(r"s\d+", ops))
        elif mnem.startswith("sub") and re.match(r"^sp, (sp, )?#", ops):
            total += int(re.search(r"#(\d+)", ops).group(1))
        else:
            m = re.search(r"\[sp, #-(\d+)\]!", ops)
            if m and mnem.startswith("str"):
                total += int(m.group(1))
    return total


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("build")
    ap.add_argument("--elf")
    ap.add_argument("--objdump", default="arm-none-eabi-objdump")
    ap.add_argument("--entry", default="Reset_Handler")
    ap.add_argument("--isr", action="append", default=[])
    ap.add_argument("--fault", action="append", default=[])
    ap.add_argument("--msp-reset", action="append", default=["HardFault_Handler"],
                    help="handlers that reload MSP before any call (do not stack on top)")
    ap.add_argument("--max", type=int, default=1024)
    ap.add_argument("--report")
    a = ap.parse_args()

    su, dynamic = read_su(a.build)
    edges = read_ci(a.build)
    funcs = disasm(a.objdump, a.elf)
    problems = [f"dynamic stack: {d}" for d in dynamic]
    frame, source = {}, {}
    for name, insns in funcs.items():
        if name in su:
            frame[name], source[name] = su[name], "su"
        else:
            frame[name], source[name] = prologue_bytes(insns), "prologue"
        for mnem, ops in insns:
            m = re.match(r"^(bl|blx|b|b\.w|b\.n|beq\.w|bne\.w)$", mnem)
            if mnem in ("blx", "bx") and re.match(r"^(r\d+|ip|lr)$", ops.strip()):
                if mnem == "blx":
                    problems.append(f"indirect call in {name}: {mnem} {ops}")
                continue
            if m:
                t = re.search(r"<([^>+]+)(\+0x[0-9a-f]+)?>", ops)
                if t and t.group(2) is None and t.group(1) != name:
                    edges.setdefault(name, set()).add(t.group(1))
    # cross-check .su against the prologue where both exist
    mismatch = [f"{n}: su {su[n]} vs prologue {prologue_bytes(funcs[n])}" for n in su
                if n in funcs and prologue_bytes(funcs[n]) > su[n]]
    problems += [f"prologue larger than .su: {m}" for m in mismatch]

    memo, path_of = {}, {}

    def deepest(n, stack=()):
        if n in stack:
            problems.append("recursion: " + " -> ".join(stack + (n,)))
            return 0
        if n in memo:
            return memo[n]
        best, best_path = 0, []
        for c in sorted(edges.get(n, ())):
            if c not in funcs and c not in su:
                continue
            d = deepest(c, stack + (n,))
            if d > best:
                best, best_path = d, path_of.get(c, [c])
        memo[n] = frame.get(n, su.get(n, 0)) + best
        path_of[n] = [n] + best_path
        return memo[n]

    lines = []
    main_d = deepest(a.entry)
    lines.append(f"thread  {a.entry}: {main_d} B  path " + " > ".join(
        f"{p}({frame.get(p, 0)})" for p in path_of[a.entry]))
    isr_max, isr_name = 0, "-"
    for i in a.isr:
        d = deepest(i) + FRAME
        lines.append(f"isr     {i}: {d} B incl. {FRAME} B frame  path " + " > ".join(
            f"{p}({frame.get(p, 0)})" for p in path_of[i]))
        if d > isr_max:
            isr_max, isr_name = d, i
    fault_max = 0
    for f in a.fault:
        d = deepest(f)
        if f in a.msp_reset:
            lines.append(f"fault   {f}: {d} B from the reloaded stack top (does not add)")
            continue
        d += FRAME
        lines.append(f"fault   {f}: {d} B incl. frame")
        fault_max = max(fault_max, d)
    total = main_d + isr_max + fault_max
    lines.append(f"WORST CASE {total} B = thread {main_d} + isr {isr_max} ({isr_name}) + fault {fault_max}"
                 f"  (limit {a.max} B)")
    nm = subprocess.run([a.objdump.replace("objdump", "nm"), a.elf], check=True, capture_output=True,
                        text=True).stdout
    sym = {p[2]: int(p[0], 16) for p in (l.split() for l in nm.splitlines()) if len(p) == 3}
    if "_sstack" in sym and "_estack" in sym:
        reserve = sym["_estack"] - sym["_sstack"]
        lines.append(f"stack reserve in the linker script: {reserve} B (margin {reserve - total} B)")
        if total > reserve:
            problems.append(f"worst case {total} B exceeds the linker's stack reserve {reserve} B")
    libs = sorted(n for n in funcs if source[n] == "prologue" and n in memo)
    if libs:
        lines.append("frames from the prologue (no .su, library code): " +
                     ", ".join(f"{n}={frame[n]}" for n in libs))
    for p in sorted(set(problems)):
        lines.append("PROBLEM: " + p)
    text = "\n".join(lines)
    print(text)
    if a.report:
        Path(a.report).write_text(text + "\n")
    if problems or total > a.max:
        print("stack_usage: FAILED", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
