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

from plant_sim.control.estimator import Estimator
from plant_sim.control.golden import GoldenController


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
