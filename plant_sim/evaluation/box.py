"""The sweep box: Monte Carlo cases, sampled independently per case from numpy
default_rng(seed); what each drawn factor does to the plant is plant_sim.evaluation.uncertainty.perturb:
    sprung mass ms        U(300, 600) kg
    bulk modulus beta     U(0.5, 1.5) x nominal
    chamber volume V      U(0.5, 1.5) x nominal
    leakage L             log-uniform x0.1 .. x10
    flow gain             U(0.7, 1.3) x nominal: scales the valve's orifice coefficient kv (kq)
    supply pressure Ps    U(1 - b, 1 + b) x nominal, b the smallest [actuator] supply_band of the
                          parameter sets (0.2: the supply's regulation band, which the sensor
                          monitor allows), with the SAME valve: kv held, so the flow gain at
                          P0, kq = kv sqrt(Ps - P0), moves with sqrt(Ps - P0); the relief setting
                          keeps its ratio to Ps (p_relief < Ps must hold)
    sensor noise          log-uniform x0.5 .. x2 on every channel's standard deviation
    sensor bias           U(-1, 1) x (1 mm, 0.01 m/s, 0.1 mm, 0.01 m/s, 20 N) on x1..x4, F
    extra delay           0 or 1 sample (probability 1/2): the valve gets the command one period late

This module only draws the cases. A case's drawn values are part of its key in the evaluation's
store (plant_sim.evaluation.store), so this file is not in the code hash: a changed box
re-runs exactly the cases whose values changed.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from plant_sim.physics.params import load_params, param_sets

BIAS_SCALE = dict(bias_susp_defl=1e-3, bias_body_vel=0.01, bias_tire_defl=1e-4,
                  bias_wheel_vel=0.01, bias_force=20.0)


def supply_band() -> float:
    """The box's supply band: the smallest [actuator] supply_band of the parameter sets (one box
    serves every set)."""
    return min(load_params(s).actuator.supply_band for s in param_sets())


def sample_cases(n: int, seed: int = 2026) -> list[dict[str, Any]]:
    rng = np.random.default_rng(seed)
    band = supply_band()
    cases = []
    for i in range(n):
        c = dict(
            index=i,
            ms=float(rng.uniform(300.0, 600.0)),
            beta_factor=float(rng.uniform(0.5, 1.5)),
            volume_factor=float(rng.uniform(0.5, 1.5)),
            leakage_factor=float(10.0 ** rng.uniform(-1.0, 1.0)),
            flow_gain_factor=float(rng.uniform(0.7, 1.3)),
            supply_factor=float(rng.uniform(1.0 - band, 1.0 + band)),
            noise_factor=float(10.0 ** rng.uniform(math.log10(0.5), math.log10(2.0))),
            bias={k: float(rng.uniform(-1.0, 1.0) * s) for k, s in BIAS_SCALE.items()},
            extra_delay=int(rng.integers(0, 2)),
            sensor_seed=int(rng.integers(0, 2 ** 31)),
        )
        cases.append(c)
    return cases
