"""Analytic frequency responses of the linear design model, per unit road height: the passive car,
the LQR with an ideal force, and the shipped law's closed loop through the actuator.

The closed loop is sampled-data and exact for the linear model: the quarter car (physics.quarter_car)
with the linearised force dynamics dF/dt = -a F + b u - c vrel (control.design.actuator_linear),
held over each period T as the simulated plant holds u and zr' (sim.closed_loop), closed by the TDC
law as GoldenController computes it (control.golden.linear_law). Small signal: the valve never
saturates and the bypass stays shut, so at the amplitudes of a real road the simulated drive may
differ (saturation, tyre lift-off, the scheduler's passive path); that difference is what the
figures show beside these curves.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from plant_sim.control import design
from plant_sim.control.golden import linear_law
from plant_sim.physics.params import Params

CURVES = ("passive", "lqr_ideal", "closed_loop")
LABELS = {"passive": "passive (linear model)", "lqr_ideal": "LQR, ideal force (linear model)",
          "closed_loop": "LQR + TDC through the actuator (linear model, sampled)"}


def _continuous(params: Params, K: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|zs''/zr| and |(zu-zr)/zr| of x' = (A - B K) x + L zr' (K = 0: the passive car)."""
    A, B, Lm = design._abl(params.vehicle)
    Acl = A - B @ K.reshape(1, 4)
    Ca = A[1:2] - B[1, 0] * K.reshape(1, 4)
    w = 2.0 * np.pi * f
    X = np.array([np.linalg.solve(1j * wi * np.eye(4) - Acl, Lm)[:, 0] * 1j * wi for wi in w])
    return np.abs(X @ Ca[0]), np.abs(X[:, 2])


def closed_loop_matrices(params: Params, cfg: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, Gamma_road, C_accel) of the sampled closed loop z(k+1) = Phi z(k) + Gamma zr'(k),
    z = [x1..x4, F, law state], zs''(k) = C_accel z(k)."""
    A, B, Lm = design._abl(params.vehicle)
    lin = design.actuator_linear(params.actuator)
    T = float(cfg["T_s"])
    Ap = np.zeros((5, 5))
    Ap[:4, :4] = A
    Ap[:4, 4] = B[:, 0]
    Ap[4, 1], Ap[4, 3], Ap[4, 4] = -lin["c"], lin["c"], -lin["a"]
    Bp = np.zeros((5, 2))                  # inputs [u, zr'], held over the period
    Bp[4, 0] = lin["b"]
    Bp[:4, 1] = Lm[:, 0]
    M = np.zeros((7, 7))
    M[:5, :5], M[:5, 5:] = Ap * T, Bp * T
    E = expm(M)
    Phi_p, G_u, G_d = E[:5, :5], E[:5, 5], E[:5, 6]
    Ac, Bc, Cc, Dc = linear_law(cfg)
    n_s = Ac.shape[0]
    Phi = np.zeros((5 + n_s, 5 + n_s))
    Phi[:5, :5] = Phi_p + np.outer(G_u, Dc[0])
    Phi[:5, 5:] = np.outer(G_u, Cc[0])
    Phi[5:, :5] = Bc
    Phi[5:, 5:] = Ac
    Gam = np.concatenate([G_d, np.zeros(n_s)])
    C_acc = np.concatenate([A[1], [B[1, 0]], np.zeros(n_s)])
    return Phi, Gam, C_acc


def _sampled(params: Params, cfg: dict, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    Phi, Gam, C_acc = closed_loop_matrices(params, cfg)
    T = float(cfg["T_s"])
    n = Phi.shape[0]
    out_a, out_t = [], []
    for fi in f:
        z = np.exp(1j * 2.0 * np.pi * fi * T)
        X = np.linalg.solve(z * np.eye(n) - Phi, Gam) * (1j * 2.0 * np.pi * fi)   # per road height
        out_a.append(abs(C_acc @ X))
        out_t.append(abs(X[2]))
    return np.array(out_a), np.array(out_t)


def linear_responses(params: Params, cfg: dict, f: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{curve: (|zs''/zr| in 1/s^2, |(zu-zr)/zr|)} at the frequencies f (Hz, below 1/(2T)) for
    every curve of CURVES."""
    f = np.asarray(f, float)
    K = np.asarray(cfg["K"], float)
    return {"passive": _continuous(params, np.zeros(4), f),
            "lqr_ideal": _continuous(params, K, f),
            "closed_loop": _sampled(params, cfg, f)}


def db(h: np.ndarray) -> np.ndarray:
    """20 log10 |h|."""
    return 20.0 * np.log10(np.abs(h))
