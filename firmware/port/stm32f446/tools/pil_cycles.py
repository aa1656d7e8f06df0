#!/usr/bin/env python3
"""Cycle estimate of one control step on the Cortex-M4 from the PIL run's SysTick counts.

qemu -icount shift=0 retires one instruction per virtual ns; the mps2-an386 SysTick runs at
25 MHz, i.e. one tick per 40 instructions (the harness re-measures this with a calibrated
loop: "#t calibration"). Instruction counts are exact to +/-1 tick per measurement.
Cycles on a real STM32F446 differ from instructions by the CPI: Cortex-M4 executes most ALU
ops in 1 cycle, loads 2, taken branches 2-4 (flash at 5 wait states is hidden by the ART
accelerator's 128-bit prefetch and 1 KiB I-cache for a loop this small). We report the load
for CPI = 1.0 (ideal), 1.5 (typical for branchy integer code) and 2.0 (pessimistic).
"""
import re
import sys

F_CPU = 180e6
EXC_CYCLES = 12 + 12  # Cortex-M4 exception entry + exit, FPU off, zero-wait-state vector fetch
PERIOD = 1e-3

text = open(sys.argv[1]).read()
cal = re.search(r"calibration insns=(\d+) ticks=(\d+)", text)
ipt = int(cal.group(1)) / int(cal.group(2)) if cal else 40.0
best = {}
for block in text.split("== ")[1:]:
    name = block.split("\n", 1)[0].strip()
    for m in re.finditer(r"#t (\S+) n=(\d+) sum=(\d+) mean=\d+ max=(\d+) at_k=(\d+)", block):
        what, n, s, mx, k = m.group(1), int(m.group(2)), int(m.group(3)), int(m.group(4)), m.group(5)
        mean_i, max_i = s / n * ipt, mx * ipt
        if what == "rx2+step_active":
            print(f"pil cycles: {name:<26s} ACTIVE step (2 rx + step): mean {mean_i:4.0f}, max {max_i:4.0f} +/-{ipt:.0f} insns (k={k})")
        if what in ("law", "est", "sens"):
            best[what] = max(best.get(what, (0, 0)), (max_i, mean_i))
            best[what + "_mean"] = max(best.get(what + "_mean", 0.0), mean_i)
        if what == "rx2+step_active":
            cur = best.get("max", (0, ""))
            if max_i > cur[0]:
                best["max"] = (max_i, name)
            best.setdefault("means", []).append(mean_i)
if "max" in best:
    mx, name = best["max"]
    mx += ipt  # round the max up by one tick of resolution
    mean = max(best["means"])
    print(f"pil cycles: instructions per tick {ipt:.2f} (calibrated)")
    if "law" in best:
        print(f"pil cycles: bare control law (ctl_lqr + ctl_force_loop): max {best['law'][0] + ipt:.0f} insns, mean {best['law'][1]:.0f}")
    print(f"pil cycles: control step (2 frames validated + estimator + LQR + TDC + pack): worst {mx:.0f} insns ({name}), mean {mean:.0f}")
    for cpi in (1.0, 1.5, 2.0):
        c = mx * cpi
        print(f"pil cycles:   CPI {cpi:.1f}: {c:6.0f} cycles = {c / F_CPU * 1e6:5.2f} us = {100 * c / (F_CPU * PERIOD):5.2f} % CPU at 1 kHz / 180 MHz")
    if "est" in best:
        # the estimator alone on the estimator vectors (it runs inside the control step above)
        emx, emean = best["est"][0] + ipt, best["est_mean"]
        print(f"pil cycles: estimator step alone (est_force_n + est_step): max {emx:.0f} insns, mean {emean:.0f}")
    if "sens" in best:
        # the sensor monitor, measured alone on its vectors (tests/vectors/sens); ecu_step runs it, so
        # the control step above includes it
        smx, smean = best["sens"][0] + ipt, best["sens_mean"]
        print(f"pil cycles: sensor monitor step alone (sens_step, part of the control step): max {smx:.0f} insns, mean {smean:.0f}")

m = re.search(r"#t port isr_sum=(\d+) isr_max=(\d+) thread_sum=(\d+) thread_max=(\d+) period_sum=(\d+) "
              r"period_max=(\d+) steps=(\d+)", text)
if m:
    isr_s, isr_m, th_s, th_m, p_s, p_m, n = (int(g) for g in m.groups())
    pmax = (p_m + 1) * ipt
    print(f"pil cycles: whole period incl. port (2 CAN RX ISRs + TIM6 ISR + drain + step + DAC + mailboxes):"
          f" mean {p_s / n * ipt:.0f}, max {pmax:.0f} insns (ISRs mean {isr_s / n * ipt:.0f},"
          f" thread mean {th_s / n * ipt:.0f})")
    for cpi in (1.0, 1.5, 2.0):
        c = pmax * cpi + 3 * EXC_CYCLES
        print(f"pil cycles:   period, CPI {cpi:.1f} + 3 x {EXC_CYCLES} exception cycles: {c:6.0f} cycles ="
              f" {100 * c / (F_CPU * PERIOD):5.2f} % CPU at 1 kHz / 180 MHz")
