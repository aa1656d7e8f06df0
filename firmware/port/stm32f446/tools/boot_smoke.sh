#!/usr/bin/env bash
# boot_smoke.sh boot|fault ELF LOG
# Boots the real flash image on qemu's netduinoplus2 (an STM32F405: same Cortex-M4 core, same
# flash/SRAM addresses and peripheral map as the F446 for what we use, but RCC, DAC, bxCAN and
# IWDG are not modelled: reads return 0, writes are only logged with -d unimp). Because no
# oscillator ever reports ready, clock_init() must time out and the image must end in its safe
# state. Checked from the register-write log:
#   1. the valve DAC is loaded with mid-scale (0 V) BEFORE its output is enabled, and that is
#      the very first DAC access after reset;
#   2. after the bounded clock waits: DAC mid-scale again, CAN1 put into init mode (off the bus)
#      and the IWDG started (KR = 0xCCCC) - fault_safe_state();
#   3. no exception was taken on the way (no HardFault: vector table, .data/.bss, stack fine);
#   4. the bypass solenoid (PA8; GPIOA is unmodelled too, its writes are logged): the first GPIOA
#      write after reset is BSRR = BR8 (pin low, de-energised) before PA8 becomes an output, PA8
#      is never set (BS8) because the core never runs, and fault_safe_state() drives it low again
#      before the DAC.
# Mode "fault" runs tests/fault_inject.c's image instead (bypass energised, valve to +5 V, then
# an undefined instruction): exactly one exception (qemu logs the UDF as "exception 1 [Undefined
# Instruction]", escalated to HardFault), after the BS8 and +5 V DAC writes, followed by the same
# safe-state sequence from HardFault_Handler, which starts with BSRR = BR8 (bypass open).
# Mode "stall" runs tests/stall_inject.c's image (bypass energised, valve +5 V, the loop reports
# STALL_HEALTHY_TICKS ticks and refreshes the IWDG, then stalls in thread mode after a marker write
# to GPIOB BSRR; TIM6 is emulated by SysTick, see that file): no safe state while the loop runs;
# after the marker no IWDG refresh, exactly PORT_STALL_TICKS (board.h) TIM6 interrupts (IRQ 54,
# exception 70), then the safe-state sequence from the stall check (BR8, PA8 output, DAC 0 V,
# CAN off the bus, IWDG started) and no fault exception.
set -euo pipefail
mode=$1; elf=$2; log=$3
mkdir -p "$(dirname "$log")"
rm -f "$log"    # else the wait below can match the previous run's log before qemu truncates it
qemu-system-arm -M netduinoplus2 -nographic -monitor none -serial none -icount shift=0 \
    -kernel "$elf" -d unimp,guest_errors,int -D "$log" 2>/dev/null &
pid=$!
# up to 60 s for the boot to reach the wait (it takes ~1 s; qemu starts slowly on a loaded machine)
for _ in $(seq 1 600); do
  grep -q 'value 0x0000cccc' "$log" 2>/dev/null && break
  # stall mode: a stall check that never fires shows as ticks going on; 50 are enough to judge
  if [ "$mode" = stall ]; then
    n70=$(grep -c 'pending nonsecure exception 70' "$log" 2>/dev/null || true)
    [ "${n70:-0}" -ge 50 ] && break
  fi
  sleep 0.1
done
kill "$pid" 2>/dev/null || true
wait "$pid" 2>/dev/null || true
[ -s "$log" ] || { echo "boot-smoke: qemu wrote no log within 60 s ($log): emulator did not run"; exit 1; }
ev=$(grep -E '^(DAC|CAN1|I2S2ext|IWDG): unimplemented device write|Taking exception' "$log" || true)
# bypass solenoid: GPIOA BSRR (0x018) and MODER (0x000) writes, exceptions, DAC writes, in order
byp=$(grep -E '^(DAC|GPIOA): unimplemented device write \(size 4, offset 0x0(18|00)|^DAC: unimplemented device write|Taking exception' "$log" | \
      sed 's/: unimplemented device write (size 4, offset /@/; s/, value /=/; s/)$//' | \
      sed 's/^Taking exception \([0-9]*\).*/EXC\1/' | tr '\n' ' ' || true)
BR8="GPIOA@0x018=0x01000000"; BS8="GPIOA@0x018=0x00000100"; PA8_OUT="GPIOA@0x000=0x00010000"
fail=0
if [ "$mode" = stall ]; then
  here=$(cd "$(dirname "$0")" && pwd)
  stall_ticks=$(sed -n 's/^#define PORT_STALL_TICKS *(\([0-9]*\)UL).*/\1/p' "$here/../board.h")
  [ -n "$stall_ticks" ] || { echo "boot-smoke: stall: PORT_STALL_TICKS not found in board.h"; exit 1; }
  # one token per event: register writes (RCC's clock enables left out), TIM6 interrupts, faults
  tok=$(grep -E 'unimplemented device write|pending nonsecure exception|Taking exception 1 ' "$log" | \
        grep -v '^RCC: ' | \
        sed -E 's/^(I2S2ext|IWDG): unimplemented device write \(size 4, offset 0x000, value (0x[0-9a-f]*)\)/KR=\2/;
                s/: unimplemented device write \(size 4, offset /@/; s/, value /=/; s/\)$//;
                s/^.*pending nonsecure exception ([0-9]+).*/EXC\1/; s/^Taking exception 1 .*/UDF/' | tr '\n' ' ')
  MARK="GPIOB@0x018=0x00000001"
  before=${tok%%"$MARK"*}; after=${tok#*"$MARK"}
  [ "$before" != "$tok" ] || { echo "boot-smoke: stall: the loop never stalled (no marker)"; echo "boot-smoke: FAILED (log: $log)"; exit 1; }
  case "$before" in *"$BS8"*"DAC@0x008=0x00000c00"*) ;; *) echo "boot-smoke: stall: bypass not energised / valve not at +5 V first"; fail=1;; esac
  case "${before#*DAC@0x008=0x00000c00}" in *"$BR8"*|*"DAC@0x008=0x00000800"*) echo "boot-smoke: stall: safe state while the loop ran"; fail=1;; esac
  refreshes=$(grep -o 'KR=0x0000aaaa' <<< "$before" | wc -l)
  [ "$refreshes" -ge 5 ] || { echo "boot-smoke: stall: the loop refreshed the IWDG $refreshes times before stalling (want >= 5)"; fail=1; }
  upto=${after%%"$BR8"*}
  ticks=$(grep -o 'EXC70' <<< "$upto" | wc -l)
  case "$after" in *"KR=0x0000aaaa"*) echo "boot-smoke: stall: IWDG refreshed after the stall"; fail=1;; esac
  [ "$ticks" -eq "$stall_ticks" ] || { echo "boot-smoke: stall: $ticks TIM6 interrupts after the stall before the safe state (want PORT_STALL_TICKS = $stall_ticks)"; fail=1; }
  want="$BR8 $PA8_OUT DAC@0x008=0x00000800 DAC@0x000=0x00000001 CAN1@0x014=0x00000000 CAN1@0x000=0x00000001 KR=0x0000cccc"
  case "$after" in *"$want"*) ;; *) echo "boot-smoke: stall: safe-state sequence not seen after the stall: ${after:0:300}"; fail=1;; esac
  if grep -qE 'UDF|EXC[1-6] ' <<< "$tok "; then echo "boot-smoke: stall: a fault exception was taken"; fail=1; fi
  [ $fail -eq 0 ] || { echo "boot-smoke: FAILED (log: $log)"; exit 1; }
  echo "boot-smoke: stall injection: loop ran $refreshes ticks (IWDG refreshed, outputs live), stalled in thread" \
       "mode -> $ticks TIM6 ticks later the stall check (ISR) opened the bypass, DAC 0 V, CAN off bus, IWDG" \
       "started: safe <= $stall_ticks x PORT_TICK_US after the last refresh, before the IWDG's 3.4 ms"
  exit 0
fi
if [ "$mode" = fault ]; then
  case "$byp" in
    "$BR8 $PA8_OUT $BS8 "*"EXC1 $BR8 $PA8_OUT DAC@0x008=0x00000800 "*) echo "boot-smoke: fault injection: bypass energised," \
        "HardFault -> PA8 driven low (bypass open) before the DAC goes to 0 V";;
    *) echo "boot-smoke: fault injection: bypass sequence unexpected: $byp"; echo "boot-smoke: FAILED (log: $log)"; exit 1;;
  esac
  seq=$(sed 's/: unimplemented device write (size 4, offset /@/; s/, value /=/; s/)$//' <<< "$ev" | \
        sed 's/^Taking exception \([0-9]*\).*/EXC\1/' | tr '\n' ' ')
  want="DAC@0x008=0x00000800 DAC@0x000=0x00000001 DAC@0x008=0x00000c00 EXC1 DAC@0x008=0x00000800 DAC@0x000=0x00000001 CAN1@0x014=0x00000000 CAN1@0x000=0x00000001 "
  # the IWDG start is the last write (logged as IWDG or I2S2ext: qemu maps both at 0x40003000)
  case "$seq" in
    "$want"*0x0000cccc*) echo "boot-smoke: fault injection: valve +5 V, undefined instruction -> HardFault ->" \
                              "DAC 0 V, CAN off bus, IWDG running";;
    *) echo "boot-smoke: fault injection: unexpected sequence: $seq"; echo "boot-smoke: FAILED (log: $log)"; exit 1;;
  esac
  exit 0
fi
first_dac=$(grep -m2 '^DAC:' <<< "$ev" | sed 's/.*offset \(0x[0-9a-f]*\), value \(0x[0-9a-f]*\)).*/\1=\2/' | tr '\n' ' ')
[ "$first_dac" = "0x008=0x00000800 0x000=0x00000001 " ] || { echo "boot-smoke: first DAC accesses '$first_dac' (want DHR12R1=0x800 then CR=EN1)"; fail=1; }
tail_ev=$(tail -4 <<< "$ev" | sed 's/: unimplemented device write (size 4, offset /@/; s/, value /=/; s/)$//' | tr '\n' ' ')
want="DAC@0x008=0x00000800 DAC@0x000=0x00000001 CAN1@0x014=0x00000000 CAN1@0x000=0x00000001 "
if ! grep -q 'value 0x0000cccc' <<< "$ev"; then echo "boot-smoke: IWDG never started"; fail=1; fi
[ "$(tail -5 <<< "$ev" | head -4 | sed 's/: unimplemented device write (size 4, offset /@/; s/, value /=/; s/)$//' | tr '\n' ' ')" = "$want" ] || \
  { echo "boot-smoke: safe-state sequence not seen; last writes: $tail_ev"; fail=1; }
if grep -q 'Taking exception' <<< "$ev"; then echo "boot-smoke: an exception was taken:"; grep 'Taking exception' <<< "$ev" | head -3; fail=1; fi
case "$byp" in
  "$BR8 $PA8_OUT "*) ;;
  *) echo "boot-smoke: first bypass writes are not BSRR=BR8 then PA8 output: $byp"; fail=1;;
esac
case "$byp" in *"$BS8"*) echo "boot-smoke: bypass solenoid energised (BS8) although the core never ran"; fail=1;; esac
case "$byp" in
  *"$BR8 $PA8_OUT DAC@0x008=0x00000800 DAC@0x000=0x00000001 ") ;;
  *) echo "boot-smoke: safe state does not drive PA8 low before the DAC: $byp"; fail=1;;
esac
[ $fail -eq 0 ] || { echo "boot-smoke: FAILED (log: $log)"; exit 1; }
echo "boot-smoke: image boots on an emulated STM32F4 (netduinoplus2): bypass pin low before output," \
     "DAC 0 V before enable; clock timeout -> safe state (bypass open, DAC 0 V, CAN off bus, IWDG running);" \
     "bypass never energised; no exception"
