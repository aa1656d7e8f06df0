#!/usr/bin/env bash
# misra.sh OUT_DIR ADDON_JSON CORE_SUPPRESSIONS "INCLUDE_FLAGS" port.c ...
# MISRA C:2012 check (cppcheck 2.10 misra addon) of the STM32F446 port, for both build variants
# (PORT_LOCKSTEP/PORT_SYNC = 0/1, 0/0, 1/1), platform arm32 (the target's type sizes). Zero unsuppressed findings
# required. Suppressions: firmware/port/stm32f446/misra-suppressions.txt (M1..M3 in
# misra-deviations.md) plus the core's list for the core headers the port includes.
# Then two checks that the deviations stay narrow:
#   - M1 scope: no integer-to-pointer cast in any port .c file (only regs.h may hold them);
#   - the check can fail: tools/misra-negative/violation.c must be reported (11.4, 15.5).
set -euo pipefail
out=$1; addon=$2; core_supp=$3; inc=$4; shift 4
port_dir=firmware/port/stm32f446
mkdir -p "$out"
common=(--quiet --error-exitcode=1 --std=c11 --language=c --platform=arm32-wchar_t4
        "--addon=$addon" "--suppressions-list=$core_supp" "--suppressions-list=$port_dir/misra-suppressions.txt"
        --template='{file}:{line}: {severity}: {id}: {message}')
for v in "0 1" "0 0" "1 1"; do
  set -- "$@"; read -r lk sy <<< "$v"; tag="lockstep$lk-sync$sy"
  mkdir -p "$out/$tag"
  # shellcheck disable=SC2086
  if ! cppcheck "${common[@]}" --enable=warning,style,portability $inc -DPORT_LOCKSTEP=$lk -DPORT_SYNC=$sy \
        --cppcheck-build-dir="$out/$tag" "$@" 2> "$out/findings-$tag.txt"; then
    cat "$out/findings-$tag.txt"; echo "misra-mcu: FAILED (PORT_LOCKSTEP=$lk PORT_SYNC=$sy)"; exit 1
  fi
done
if grep -nE '\(\s*(const\s+)?volatile\s+[a-z0-9_]+\s*\*\s*\)' "$@" | grep -v '^\s*\*'; then
  echo "misra-mcu: FAILED: integer-to-pointer cast outside regs.h (deviation M1 scope)"; exit 1
fi
mkdir -p "$out/neg"
if cppcheck "${common[@]}" --cppcheck-build-dir="$out/neg" "$port_dir/tools/misra-negative/violation.c" \
     2> "$out/neg.txt"; then
  echo "misra-mcu: FAILED: the check accepted tools/misra-negative/violation.c"; exit 1
fi
grep -q 'misra-c2012-11.4' "$out/neg.txt" && grep -q 'misra-c2012-15.5' "$out/neg.txt" || {
  cat "$out/neg.txt"; echo "misra-mcu: FAILED: expected 11.4 and 15.5 on the negative sample"; exit 1; }
echo "misra-mcu: 0 unsuppressed findings in $# port files (3 build variants); negative sample rejected" \
     "($(grep -c misra-c2012 "$out/neg.txt") findings); deviations: $port_dir/misra-deviations.md"
