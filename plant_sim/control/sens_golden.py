"""Bit-exact golden model of the sensor-health monitor (firmware/core/sens.c), in Python integers.

`SensorMonitor(fx)` with fx = plant_sim.control.sens_monitor.to_fixed(params) runs sens_step
operation for operation: the same saturating counters, comparisons and latches. Tested
bit-identical against the C on the monitor vectors (tests/vectors/sens, plant_sim.control.sens_vectors).

    mon = SensorMonitor(to_fixed(params))
    status, faulty = mon.step((body_accel, wheel_accel, travel, p_a, p_b), (b_s_q16, b_u_q16))
    mon.why            # per channel: SENS_WHY_* bits, latched
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

N_CH, N_BIAS, N_DRIFT = 5, 2, 3
CH_PRESS_A, CH_PRESS_B, DRIFT_PSUM = 3, 4, 2
UINT16_MAX = (1 << 16) - 1
# sens_status_t, SENS_WHY_* (sens.h)
SENS_OK, SENS_FAULT = 0, 1
WHY_STUCK, WHY_SATURATED, WHY_DRIFT = 1, 2, 4
WHY_NAMES = {WHY_STUCK: "stuck", WHY_SATURATED: "saturated", WHY_DRIFT: "drift"}


def _count(cond: bool, n: int) -> int:
    """sens.c count_if: +1 (saturating at UINT16_MAX) while cond holds, else 0."""
    return min(n + 1, UINT16_MAX) if cond else 0


class SensorMonitor:
    def __init__(self, fx: Mapping[str, Any]) -> None:
        self.fx = fx
        self.reset()

    def reset(self) -> None:
        self.last = [0] * N_CH
        self.repeats = [0] * N_CH
        self.beyond = [0] * N_DRIFT
        self.why = [0] * N_CH
        self.psum_acc = 0
        self.psum_n = 0
        self.started = False

    def _reading(self, i: int, v: int) -> int:
        """sens.c check_reading."""
        fx = self.fx
        at_rail = v >= fx["rail"][i] or v <= fx["rail_lo"][i]
        self.repeats[i] = _count(self.started and v == self.last[i], self.repeats[i])
        self.last[i] = v
        if at_rail:
            if self.repeats[i] >= fx["sat_repeats"][i]:
                self.why[i] |= WHY_SATURATED
        elif self.repeats[i] >= fx["stuck_repeats"][i]:
            self.why[i] |= WHY_STUCK
        return (1 << i) if self.why[i] else 0

    def _bias(self, i: int, b: int) -> int:
        """sens.c check_bias."""
        lim = self.fx["bias_limit_q16"][i]
        self.beyond[i] = _count(b > lim or b < -lim, self.beyond[i])
        if self.beyond[i] >= self.fx["drift_periods"]:
            self.why[i] |= WHY_DRIFT
        return (1 << i) if self.why[i] else 0

    def _psum(self, p_a: int, p_b: int) -> None:
        """sens.c check_psum."""
        fx = self.fx
        s = p_a + p_b
        window = 1 << fx["psum_learn_log2"]
        if self.psum_n < window:            # learning the reference (the mean of the first sums)
            self.psum_acc += s
            self.psum_n += 1
            return
        ref = self.psum_acc // window       # C's division of a non-negative sum
        dev = s * window - self.psum_acc
        off = ref < fx["psum_lo"] or ref > fx["psum_hi"] or abs(dev) > fx["psum_dev_q"]
        self.beyond[DRIFT_PSUM] = _count(off, self.beyond[DRIFT_PSUM])
        if self.beyond[DRIFT_PSUM] >= fx["drift_periods"]:
            self.why[CH_PRESS_A] |= WHY_DRIFT
            self.why[CH_PRESS_B] |= WHY_DRIFT

    def step(self, y: Sequence[int], bias_q16: Sequence[int], p_fresh: bool = True) -> tuple[int, int]:
        """(status, faulty channel mask) for one period's readings (counts: body, wheel, travel,
        pressure A, pressure B) and the estimator's posterior bias states b_s, b_u (Q16.16 counts);
        p_fresh False (sens_press_t.fresh): the pressures are not read this period."""
        mask = 0
        for i in range(N_BIAS):
            mask |= self._bias(i, int(bias_q16[i]))
        if p_fresh:
            self._psum(int(y[CH_PRESS_A]), int(y[CH_PRESS_B]))
        for i in range(N_CH):
            read = p_fresh or i < CH_PRESS_A
            mask |= self._reading(i, int(y[i])) if read else ((1 << i) if self.why[i] else 0)
        self.started = True
        return (SENS_FAULT if mask else SENS_OK), mask
