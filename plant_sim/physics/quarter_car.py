"""Linear 2-DOF quarter car, paper eqs 1-4 (docs/model-reference.md).

State x = [zs - zu, zs', zu - zr, zu'] measured from static equilibrium, input fa (N, acts up on
the sprung mass and down on the unsprung mass), disturbance zr' (road velocity, m/s):
    x' = A x + B fa + L zr'
"""
from __future__ import annotations

import numpy as np

from plant_sim.physics.params import Vehicle


def linear_model(vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A (4x4), B (4,), L (4,)) exactly as printed in docs/model-reference.md."""
    ms, mu, bs, bt, ks, kt = (vehicle.ms, vehicle.mu, vehicle.bs, vehicle.bt, vehicle.ks, vehicle.kt)
    A = np.array(
        [
            [0.0, 1.0, 0.0, -1.0],
            [-ks / ms, -bs / ms, 0.0, bs / ms],
            [0.0, 0.0, 0.0, 1.0],
            [ks / mu, bs / mu, -kt / mu, -(bs + bt) / mu],
        ]
    )
    B = np.array([0.0, 1.0 / ms, 0.0, -1.0 / mu])
    L = np.array([0.0, 0.0, -1.0, bt / mu])
    return A, B, L


def static_tyre_load(vehicle: Vehicle) -> float:
    """N, tyre compression force at rest: the whole car's weight."""
    return (vehicle.ms + vehicle.mu) * vehicle.g


def static_tyre_deflection(vehicle: Vehicle) -> float:
    """m, tyre compression at rest; x3 = -this is where the tyre leaves the road (bt aside)."""
    return static_tyre_load(vehicle) / vehicle.kt
