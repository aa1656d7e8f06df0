"""Golden (double-precision) estimated-state controller (docs/estimator.md): the shipped golden
controller (plant_sim.control.golden.GoldenController, unchanged) closed on the state estimate of
plant_sim.control.estimator instead of the bus's full state.

Per period k:  z+(k) = estimator.update(y(k), F(k));  (r, u) = golden.step(x_hat(k), F(k));
estimator.predict(F(k)).  The force loop, the scheduler and the monitor see x_hat where the
full-state controller sees the measured x (vrel = x2_hat - x4_hat included) and the strut's own
force (from the chamber pressures). Written to be mirrored in fixed point: see docs/control-law.md,
"Estimated-state controller (LQG)", for the Q-formats and the scaling plan.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from plant_sim.control.est_golden import FixedEstimator, q16_to_i16, rshift_round, sat32
from plant_sim.control.est_header import to_fixed
from plant_sim.control.estimator import Estimator, count_scales
from plant_sim.control.golden import GoldenController
from plant_sim.physics.params import Params
from plant_sim.physics.sensors import StrutMeasurement


class GoldenLqgController:
    """`GoldenLqgController(controller_config, estimator_design)`; `step(y, F) -> (r, u)` with
    y = [zs'', zu'', x1] and F the measured force; the golden model's outputs and flags."""

    def __init__(self, config: dict, design: dict) -> None:
        self.inner = GoldenController(config)
        self.estimator = Estimator(design)

    def reset(self) -> None:
        self.inner.reset()
        self.estimator.reset()

    def step(self, y: npt.ArrayLike, F: float) -> tuple[float, float]:
        self.estimator.update(y, F)
        out = self.inner.step(self.estimator.x, F)
        self.estimator.predict(F)
        return out

    @property
    def x_hat(self) -> np.ndarray:
        """The a-posteriori estimate the last step used, [x1, x2, x3, x4, b_s, b_u, f0, w]."""
        return self.estimator.posterior

    @property
    def saturated(self) -> bool:
        return self.inner.saturated

    @property
    def r_saturated(self) -> bool:
        return self.inner.r_saturated

    @property
    def strut_active(self) -> bool:
        return self.inner.strut_active

    def set_applied(self, u_a: float) -> None:
        self.inner.set_applied(u_a)


class FixedLqgController(GoldenLqgController):
    """The ECU's path (firmware/core/ecu.c, estimate() then the law) with the golden law: the
    strut's readings go in as the counts the bus carries (each part's LSB), the fixed-point
    estimate (plant_sim.control.est_golden, bit-exact with est.c) gives x_hat in the core's state
    counts and the force Ap (pA - pB) (est_force_n) rounded to whole N as the core's TDC loop
    reads it; the golden law gets both in SI. `step_strut(meas)` with a StrutMeasurement;
    `step(y, F)` as GoldenLqgController's (y in SI, F split into the two pressures' difference).
    `x_in`, `f_in` are what the law got (after round_inputs, the vector writer's formatter),
    `counts` the step's readings in counts [body, wheel, travel, pA, pB]."""

    reads_strut = True

    def __init__(self, config: dict, design: dict, params: Params,
                 round_inputs: Callable[[np.ndarray, float], tuple[np.ndarray, float]] | None = None) -> None:
        self.inner = GoldenController(config)
        self.fixed = FixedEstimator(to_fixed(design, params))
        s = params.strut_sensors
        self._y_lsb = np.array([s.body_accel_lsb, s.wheel_accel_lsb, s.height_lsb])
        self._p_lsb = s.pressure_lsb
        self._f_lsb = params.actuator.Ap * s.pressure_lsb
        self._z_scale, _ = count_scales(params)
        self._round = round_inputs
        self.f_zero = 0          # the force zero (ecu.c force_zeroed), Q16.16 N
        self.f_zero_age = 0
        self.x_in = np.zeros(4)
        self.f_in = 0.0
        self.counts = [0] * 5

    def reset(self) -> None:
        self.inner.reset()
        self.fixed.reset()
        self.f_zero = 0
        self.f_zero_age = 0

    def _force_zeroed(self, f: int) -> int:
        """ecu.c force_zeroed: over the first sched_settle steps (the strut force-free) the
        pressure difference's offset is learnt (Q16.16 N, 2^-shift; the first step takes F),
        then subtracted."""
        g = self.inner
        shift = getattr(g, "sched_zero_shift", 0) if g.sched_on else 0
        if shift == 0 or g.mode != "tdc":
            return f
        if self.f_zero_age < g.sched_settle:
            self.f_zero = f if self.f_zero_age == 0 else sat32(self.f_zero + rshift_round(f - self.f_zero, shift))
            self.f_zero_age += 1
        return sat32(f - self.f_zero)

    def estimate_counts(self, y: Sequence[int], p_a: int, p_b: int) -> tuple[np.ndarray, float]:
        """The core's estimate() on readings in counts (as the bus carries them): (x_hat in SI,
        the force in whole N) as the law gets them; no law step."""
        f = self._force_zeroed(self.fixed.force_n(p_a, p_b))
        x_counts, _status = self.fixed.step(y, f, f)
        x = np.asarray(x_counts, float) * self._z_scale[:4]
        F = float(q16_to_i16(f))
        if self._round is not None:
            x, F = self._round(x, F)
        self.x_in, self.f_in = x, F
        self.counts = [*(int(v) for v in y), p_a, p_b]
        return x, F

    def estimate(self, meas: StrutMeasurement) -> tuple[np.ndarray, float]:
        """estimate_counts of a StrutMeasurement (SI readings on the parts' LSB grids)."""
        y = [int(v) for v in np.rint(np.asarray(meas.y, float) / self._y_lsb)]
        return self.estimate_counts(y, int(round(meas.pressure_a / self._p_lsb)),
                                    int(round(meas.pressure_b / self._p_lsb)))

    def step_strut(self, meas: StrutMeasurement) -> tuple[float, float]:
        return self.inner.step(*self.estimate(meas), wheel_innov=self.fixed.innovation[1])

    def step(self, y: npt.ArrayLike, F: float) -> tuple[float, float]:
        counts = [int(v) for v in np.rint(np.asarray(y, float) / self._y_lsb)]
        dp = int(round(F / self._f_lsb))
        x, f = self.estimate_counts(counts, max(dp, 0), max(-dp, 0))
        return self.inner.step(x, f, wheel_innov=self.fixed.innovation[1])

    @property
    def x_hat(self) -> np.ndarray:
        return np.asarray(self.fixed.post, float) / 65536.0 * self._z_scale
