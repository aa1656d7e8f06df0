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

import numpy as np
import numpy.typing as npt

from plant_sim.control.est_golden import FixedEstimator
from plant_sim.control.est_header import to_fixed
from plant_sim.control.estimator import Estimator, count_scales
from plant_sim.control.golden import GoldenController
from plant_sim.physics.params import Params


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
    """The same golden law on the fixed-point estimate (plant_sim.control.est_golden, bit-exact
    with firmware/core/est.c): the readings y (whole LSBs) and the force F = Ap LSB_p (cA - cB)
    go in as the core's counts, x_hat comes back in the LQR's CAN counts (as ctl_lqr gets it)
    and is handed to the law in SI. `step(y, F)` as GoldenLqgController's."""

    def __init__(self, config: dict, design: dict, params: Params) -> None:
        self.inner = GoldenController(config)
        self.fixed = FixedEstimator(to_fixed(design, params))
        s = params.strut_sensors
        self._y_lsb = np.array([s.body_accel_lsb, s.wheel_accel_lsb, s.height_lsb])
        self._f_lsb = params.actuator.Ap * s.pressure_lsb
        self._z_scale, _ = count_scales(params)
        self._x = np.zeros(4)

    def reset(self) -> None:
        self.inner.reset()
        self.fixed.reset()

    def step(self, y: npt.ArrayLike, F: float) -> tuple[float, float]:
        counts = [int(v) for v in np.rint(np.asarray(y, float) / self._y_lsb)]
        dp = int(round(F / self._f_lsb))
        f = self.fixed.force_n(max(dp, 0), max(-dp, 0))
        x_counts, _status = self.fixed.step(counts, f, f)
        self._x = np.asarray(x_counts, float) * self._z_scale[:4]
        return self.inner.step(self._x, F)

    @property
    def x_hat(self) -> np.ndarray:
        return np.asarray(self.fixed.post, float) / 65536.0 * self._z_scale
