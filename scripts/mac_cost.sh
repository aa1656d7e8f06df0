#!/usr/bin/env bash
# The aggregated MAC's cost on an emulated Cortex-M4 (a benchmark: prints numbers). Builds
# tests/firmware/bench/mac_cost_arm.c with firmware/core's mac.c and auth.c and the generated DBC
# code, with the flash image's compiler and flags (mk/mcu.mk MCU_CORE_CFLAGS: -O2 for cortex-m4),
# on the PIL's start-up (firmware/port/stm32f446/pil), and runs it in qemu mps2-an386 with
# -icount shift=0 (one instruction per ns; SysTick at 25 MHz: 40 instructions per tick).
#   usage: scripts/mac_cost.sh [BUILD_DIR]      (make generated first)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/build/mac-cost}
mkdir -p "$out"
cd "$root"
cflags="-mcpu=cortex-m4 -mthumb -mfloat-abi=soft -std=c11 -O2 -ffunction-sections -fdata-sections -ffreestanding -fno-common -Ifirmware/core -Ifirmware/generated -Ifirmware/port/stm32f446"
arm-none-eabi-gcc $cflags --specs=rdimon.specs -nostartfiles -Wl,--gc-sections \
  -T firmware/port/stm32f446/pil/mps2_an386.ld \
  tests/firmware/bench/mac_cost_arm.c firmware/core/mac.c firmware/core/auth.c firmware/generated/suspension.c \
  firmware/port/stm32f446/pil/pil_startup.c firmware/port/stm32f446/crt.c -o "$out/mac_cost.elf"
arm-none-eabi-size "$out/mac_cost.elf" | tail -1 | awk '{print "mac_cost: image text " $1 " B (harness, newlib and all)"}'
# the MAC's own flash: the text of mac.o and auth.o as the image's compiler makes them
for f in mac auth; do
  arm-none-eabi-gcc $cflags -c firmware/core/$f.c -o "$out/$f.o"
done
arm-none-eabi-size "$out/mac.o" "$out/auth.o" | awk 'NR > 1 {s += $1; print "  " $6 ": text " $1 " B"} END {print "mac_cost: mac.o + auth.o " s " B of flash (the core budget: mk/mcu.mk MCU_CORE_FLASH_MAX)"}'
timeout 120 qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none -icount shift=0 \
  -semihosting-config enable=on,target=native -kernel "$out/mac_cost.elf"
