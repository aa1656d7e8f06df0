#!/usr/bin/env python3
"""No FPU instructions and no soft-float library calls in the core.

For every object given: disassemble (objdump -d) and reject
  - any VFP/NEON instruction (Thumb-2 mnemonics v*, e.g. vadd.f32, vmov, vldr, vpush, vmrs),
  - any coprocessor access to cp10/cp11 (the FPU's coprocessor numbers),
  - any call or reference to a soft-float helper (__aeabi_f*/__aeabi_d* arithmetic, compare and
    conversions, __addsf3 ... __truncdfsf2 and friends) or a libm function,
  - an object whose build attributes claim FP hardware (Tag_FP_arch / Tag_ABI_VFP_args).
With --image, the linked ELF is checked the same way (no soft-float helper may be linked in).
--self-test proves the check can fail: it compiles a float function with the hard-float ABI
and one with the soft-float ABI and requires both to be rejected, and an integer one accepted.
"""
import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

SOFTFLOAT = re.compile(
    r"\b(__aeabi_(fadd|fsub|frsub|fmul|fdiv|fcmp\w*|cfcmp\w*|cfrcmp\w*|f2\w+|i2f|ui2f|l2f|ul2f|"
    r"dadd|dsub|drsub|dmul|ddiv|dcmp\w*|cdcmp\w*|cdrcmp\w*|d2\w+|i2d|ui2d|l2d|ul2d)|"
    r"__(add|sub|mul|div|neg)(sf|df)3|__(fix|fixuns)(sf|df)(si|di)|__float(un)?(si|di)(sf|df)|"
    r"__extendsfdf2|__truncdfsf2|__(eq|ne|lt|le|gt|ge|un|cmp)(sf|df)2|"
    r"(sqrtf?|sinf?|cosf?|tanf?|expf?|logf?|powf?|fabsf?|floorf?|ceilf?|roundf?|lroundf?|llroundf?))\b")
VFP_INSN = re.compile(r"^\s+[0-9a-f]+:\s+(?:[0-9a-f]{4}\s?){1,2}\s+(v[a-z]+[.\w]*)\b")
COPROC = re.compile(r"\b(mcr2?|mrc2?|mcrr2?|mrrc2?|cdp2?|ldc2?l?|stc2?l?)\s+(p10|p11|10|11)\b")


def check(objdump, readelf, nm, path):
    bad = []
    dis = subprocess.run([objdump, "-d", path], check=True, capture_output=True, text=True).stdout
    func = "?"
    for line in dis.splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if m:
            func = m.group(1)
            if SOFTFLOAT.search(func):
                bad.append(f"{path}: soft-float/libm function linked: {func}")
            continue
        m = VFP_INSN.match(line)
        if m:
            bad.append(f"{path}: {func}: FPU instruction: {line.strip()}")
        if COPROC.search(line):
            bad.append(f"{path}: {func}: FPU coprocessor access: {line.strip()}")
        if ("bl" in line or "b.w" in line) and SOFTFLOAT.search(line.split(";")[0].split("<")[-1]):
            bad.append(f"{path}: {func}: soft-float call: {line.strip()}")
    syms = subprocess.run([nm, "-u", path], check=True, capture_output=True, text=True).stdout
    for s in syms.split():
        if SOFTFLOAT.fullmatch(s):
            bad.append(f"{path}: references soft-float/libm symbol {s}")
    attrs = subprocess.run([readelf, "-A", path], check=True, capture_output=True, text=True).stdout
    for tag in ("Tag_FP_arch", "Tag_ABI_VFP_args", "Tag_Advanced_SIMD_arch"):
        if tag in attrs:
            bad.append(f"{path}: build attributes claim FP hardware ({tag})")
    return bad


def self_test(a):
    src = {"hard": "float f(float x){return x*1.5f+2.0f;}\n",
           "soft": "double f(double x){return x/3.0;}\n",
           "int": "int f(int x){return (x*3)>>1;}\n"}
    flags = {"hard": ["-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"], "soft": ["-mfloat-abi=soft"],
             "int": ["-mfloat-abi=soft"]}
    ok = True
    with tempfile.TemporaryDirectory() as d:
        for k, code in src.items():
            c, o = Path(d, k + ".c"), Path(d, k + ".o")
            c.write_text(code)
            subprocess.run([a.cc, "-mcpu=cortex-m4", "-mthumb", "-O2", "-c", str(c), "-o", str(o)]
                           + flags[k], check=True)
            found = check(a.objdump, a.readelf, a.nm, str(o))
            want_bad = k != "int"
            if bool(found) != want_bad:
                ok = False
                print(f"check_nofpu self-test: {k}: expected {'findings' if want_bad else 'none'}, got {found}")
    print("check_nofpu self-test: " + ("passed (hard-float and soft-float samples rejected, integer accepted)"
                                       if ok else "FAILED"))
    return ok


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("objects", nargs="*")
    ap.add_argument("--image", action="append", default=[])
    ap.add_argument("--prefix", default="arm-none-eabi-")
    ap.add_argument("--self-test", action="store_true")
    a = ap.parse_args()
    a.objdump, a.readelf, a.nm, a.cc = (a.prefix + t for t in ("objdump", "readelf", "nm", "gcc"))
    rc = 0
    if a.self_test and not self_test(a):
        rc = 1
    bad = []
    for o in a.objects + a.image:
        bad += check(a.objdump, a.readelf, a.nm, o)
    for b in bad:
        print("check_nofpu: " + b)
    if bad:
        rc = 1
    n = len(a.objects) + len(a.image)
    if n:
        print(f"check_nofpu: {n} files, {'FAILED' if bad else 'no FPU instructions, no soft-float calls'}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
