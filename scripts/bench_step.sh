#!/usr/bin/env bash
# Benchmark (not a test): instruction count of one control step (validate the two sensor frames +
# LQR + TDC + supervisor + pack ECU_ValveCmd/ECU_Status) with valgrind callgrind over a 10 s
# vector run, fixed-point core vs a double-precision C build of the same step, same run.
# Also: stack per step (-fstack-usage / -fcallgraph-info, host and Cortex-M4) and static RAM.
#   bash scripts/bench_step.sh [VECTOR.csv]        (make bench-step)
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p build/fw/bench
# a private directory per run: concurrent `make bench`/`make test` runs in the same checkout
# must not append to each other's callgrind files
B=$(mktemp -d build/fw/bench/run.XXXXXX)
trap 'rm -f "$B"/*.cg' EXIT
VEC=${1:-}
if [ -z "$VEC" ]; then   # the design's 10 s seed TDC drive, else the self-made vector (repeated)
  for v in tests/vectors/seed_tdc_drive.csv tests/firmware/vectors/self_seed_tdc.csv; do
    if [ -f "$v" ]; then VEC=$v; break; fi
  done
fi
CC=${CC:-gcc}
OPT=${BENCH_OPT:--O2}
INC="-Ifirmware/core -Ifirmware/generated -Itests/firmware/bench"
CORE=$(ls firmware/core/*.c)
GEN=$(ls firmware/generated/*.c)
$CC -std=c11 $OPT -g $INC -o $B/bench_fixed tests/firmware/bench/bench_fixed.c $CORE $GEN -lm
$CC -std=c11 $OPT -g $INC -o $B/bench_double tests/firmware/bench/bench_double.c firmware/core/crc8.c $GEN -lm

run() {  # $1 = name
  rm -f $B/$1.cg
  valgrind --tool=callgrind --collect-atstart=no --combine-dumps=yes --dump-instr=no \
    --callgrind-out-file=$B/$1.cg $B/$1 "$VEC" 2>$B/$1.vg.log
}
run bench_fixed
run bench_double

stats() {  # per-part totals, skipping the setup dump
  # one part per step; the setup dump and the empty final dump at exit are not steps
  awk '/^desc: Trigger: Client Request: setup/{skip=1} /^totals:/{ if (!skip && $2 > 0) print $2; skip=0 }' $B/$1.cg |
    awk '{n++; s+=$1; if ($1>m) m=$1; if (min==""||$1<min) min=$1} END {
      if (n != 9970) { printf "ERROR: %d measured steps, expected 9970 (incomplete callgrind run?)\n", n; exit 1 }
      printf "%d steps: mean %.0f, max %d, min %d instructions/step\n", n, s/n, m, min}'
}
echo "vector: $VEC (repeated to 10 s), $CC $OPT"
echo "fixed-point core : $(stats bench_fixed)"
echo "double precision : $(stats bench_double)"
echo "outputs (sum of CMD_Voltage mV + frame counts over the run; equal up to 1 mV roundings):"
$B/bench_fixed "$VEC"
$B/bench_double "$VEC"

# ---- stack per step ------------------------------------------------------------------------
stack_report() {  # $1 = compiler, $2 = flags, $3 = tag
  local d=$B/stack-$3
  rm -rf "$d"; mkdir -p "$d"
  for f in $CORE $GEN; do
    $1 -std=c11 $2 $INC -fstack-usage -fcallgraph-info=su -c "$f" -o "$d/$(basename "${f%.c}").o"
  done
  python3 scripts/stack_depth.py "$d" ecu_step ecu_receive
  local bss_data
  bss_data=$(${1%gcc}size -t "$d"/*.o | awk '/TOTAL/{print "text " $1 ", data " $2 ", bss " $3}')
  echo "  static RAM of core + generated objects ($3): $bss_data bytes (state lives in the port's ecu_t)"
}
echo "stack (worst path from each entry point, bytes):"
stack_report gcc "-O2" host-x86_64
if command -v arm-none-eabi-gcc >/dev/null; then
  stack_report arm-none-eabi-gcc "-O2 -mcpu=cortex-m4 -mthumb -mfloat-abi=soft" cortex-m4
fi
