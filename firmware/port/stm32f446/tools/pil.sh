#!/usr/bin/env bash
# pil.sh QEMU_CMD OUT_DIR DEFAULT_PARAMS [vector.csv ...]
# Processor-in-the-loop check: every input (the built-in integer scenario, then each golden
# vector) runs through the core on the host build and on the emulated Cortex-M4; the outputs
# (every step's state, r, u, fault flags and the exact bytes of every transmitted frame) must
# be byte-identical. Timing lines (#t, ARM only) are split off into the cycle report.
# Each vector runs with the harness of its own parameter set (first line "# params=<set>"):
# OUT_DIR/<set>/pil.elf (Cortex-M4) and OUT_DIR/<set>/pil-host; the scenario uses DEFAULT_PARAMS.
set -euo pipefail
qemu=$1; out=$2; default=$3; shift 3
mkdir -p "$out"
inputs=(--synthetic "$@")
fail=0
: > "$out/timing.txt"
for in in "${inputs[@]}"; do
  name=$(basename -- "$in" .csv); name=${name#--}
  set_=$default
  if [ "$in" != --synthetic ]; then
    set_=$(head -1 "$in" | sed -n 's/.*params=\([A-Za-z0-9_]*\).*/\1/p')
    set_=${set_:-$default}
  fi
  elf=$out/$set_/pil.elf; host=$out/$set_/pil-host
  [ -x "$host" ] && [ -f "$elf" ] || { echo "pil: $name: no harness for params=$set_"; fail=1; continue; }
  "$host" "$in" > "$out/$name.host.txt"
  # shellcheck disable=SC2086
  timeout 600 $qemu -semihosting-config enable=on,target=native,arg=pil,arg="$in" -kernel "$elf" \
      > "$out/$name.arm.raw" || { echo "pil: $name: qemu exited with $?"; fail=1; }
  grep -v '^#t ' "$out/$name.arm.raw" > "$out/$name.arm.txt" || true
  { echo "== $name"; grep '^#t ' "$out/$name.arm.raw" || true; } >> "$out/timing.txt"
  rows=$(grep -c '^[0-9]' "$out/$name.host.txt" || true)
  if [ "$rows" -gt 0 ] && cmp -s "$out/$name.host.txt" "$out/$name.arm.txt"; then
    echo "pil: $name (params=$set_): $rows steps, host and Cortex-M4 outputs bit-identical"
  else
    echo "pil: $name: MISMATCH or no steps ($rows rows); first differences:"
    diff "$out/$name.host.txt" "$out/$name.arm.txt" | head -5 || true
    fail=1
  fi
done
[ $# -gt 0 ] || echo "pil: no golden vectors in tests/vectors yet: built-in scenario only"
# whole control period with the port's drivers (registers remapped into SRAM)
if [ -f "$out/port/pil-port.elf" ]; then
  # shellcheck disable=SC2086
  if timeout 600 $qemu -semihosting-config enable=on,target=native -kernel "$out/port/pil-port.elf" \
       > "$out/port.raw"; then
    { echo "== port"; grep '^#t ' "$out/port.raw" || true; } >> "$out/timing.txt"
  else
    echo "pil: port period harness failed"; cat "$out/port.raw"; fail=1
  fi
fi
python3 "$(dirname "$0")/pil_cycles.py" "$out/timing.txt" | tee "$out/cycles.txt"
if [ $fail -ne 0 ]; then echo "pil: FAILED"; exit 1; fi
echo "pil: PASSED (${#inputs[@]} inputs)"
