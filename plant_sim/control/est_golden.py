"""Bit-exact golden model of the fixed-point estimator (firmware/core/est.c), in Python integers.

`FixedEstimator(fx)` with fx = plant_sim.control.est_header.to_fixed(design, params) runs the
core's est_step operation for operation: the same Q-formats, the same round-to-nearest (ties
toward +inf) shifts, the same int32 saturations. Tested bit-identical against the C on the
estimator vectors (tests/vectors/est, plant_sim.control.est_vectors) and against the
double-precision plant_sim.control.estimator within the tolerances stated there.

    est = FixedEstimator(to_fixed(design, params))
    x_counts, status = est.step((body_accel, wheel_accel, travel), f_meas_q16, f_in_q16)
    est.post            # z+(k), Q16.16 counts (ints), as est_state_t.post
    est.innovation      # e(k) = y~ - C z- - D F - H d, Q16.16 sensor counts (est.c innovation())
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from plant_sim.control.est_header import FRAC

N_Z, N_Y, N_X = 8, 3, 4
X3, X4, F0, W = 2, 3, 6, 7
Y_FRAC = FRAC["q16"]
D_FRAC = 12          # the lift-off term d in Q20.12 N (est.c EST_D_FRAC)
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1
INT16_MIN, INT16_MAX = -(1 << 15), (1 << 15) - 1
# est_status_t
EST_OK, EST_SATURATED = 0, 1


def rshift_round(v: int, sh: int) -> int:
    """fxp_rshift_round: floor(v / 2^sh + 1/2)."""
    return (v + (1 << (sh - 1))) >> sh if sh > 0 else v


def q16_to_i16(v: int) -> int:
    """fxp_q16_to_i16: a Q16.16 value to the nearest integer, saturated to int16."""
    return min(max(rshift_round(v, Y_FRAC), INT16_MIN), INT16_MAX)


def sat32(v: int) -> int:
    return INT32_MAX if v > INT32_MAX else (INT32_MIN if v < INT32_MIN else v)


class FixedEstimator:
    def __init__(self, fx: Mapping[str, Any]) -> None:
        self.fx = fx
        self.reset()

    def reset(self) -> None:
        self.z = [0] * N_Z           # the prior z-(k)
        self.post = [0] * N_Z        # the posterior z+(k) of the last step
        self.innovation = [0] * N_Y  # e(k) of the last step
        self.y_prev: list[int] | None = None
        self._sat = False

    def _sat32(self, v: int) -> int:
        r = sat32(v)
        if r != v:
            self._sat = True
        return r

    def force_n(self, p_a: int, p_b: int) -> int:
        """est_force_n: Ap (pA - pB) in Q16.16 N."""
        return sat32((p_a - p_b) * self.fx["ap_lsb_q16"])

    def lift(self, z: Sequence[int]) -> int:
        fx = self.fx
        if not fx["lift_off"]:
            return 0
        acc = fx["kt_q24"] * z[X3] + fx["bt_q24"] * (z[X4] - z[W]) - fx["f0_static_n"] * (1 << FRAC["lift"])
        if acc <= 0:
            return 0
        return self._sat32(rshift_round(acc, FRAC["lift"] + Y_FRAC - D_FRAC))

    def step(self, y: Sequence[int], f_meas: int, f_in: int) -> tuple[list[int], int]:
        fx = self.fx
        self._sat = False
        y = [int(v) for v in y]
        prev = y if self.y_prev is None else self.y_prev
        self.y_prev = y
        cf, mf, pf = FRAC["c"], FRAC["m"], FRAC["phi"]
        y_fast = [y[i] * (1 << Y_FRAC) + rshift_round((y[i] - prev[i]) * fx["delag_q28"][i], FRAC["delag"] - Y_FRAC)
                  for i in range(N_Y)]
        z = self.z
        d = self.lift(z)
        e = []
        for i in range(N_Y):
            acc = sum(c * v for c, v in zip(fx["c_q28"][i], z)) + fx["d_q28"][i] * f_meas
            pred = rshift_round(acc, cf) + rshift_round(fx["h_q28"][i] * d, cf + D_FRAC - Y_FRAC)
            e.append(self._sat32(y_fast[i] - pred))
        post = [self._sat32(z[j] + rshift_round(sum(m * v for m, v in zip(fx["m_q26"][j], e)), mf))
                for j in range(N_Z)]
        x = []
        for i in range(N_X):
            c = rshift_round(post[i], Y_FRAC)
            xc = min(max(c, INT16_MIN), INT16_MAX)
            if xc != c:
                self._sat = True
            x.append(xc)
        d = self.lift(post)
        # x through Phi - I, Gam (F_in + f0), E d; b_s, b_u, f0 unchanged; w = 0 (est.h)
        self.z = [self._sat32(post[i] + rshift_round(sum(p * v for p, v in zip(fx["phi_q30"][i], post))
                                                     + fx["gam_q30"][i] * (f_in + post[F0]), pf)
                              + rshift_round(fx["e_q30"][i] * d, pf + D_FRAC - Y_FRAC))
                  for i in range(N_X)] + post[N_X:W] + [0]
        self.post = post
        self.innovation = e
        return x, (EST_SATURATED if self._sat else EST_OK)
