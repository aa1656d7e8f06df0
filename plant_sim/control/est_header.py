"""Fixed-point estimator header for the firmware core (firmware/generated/est_config.h).

`to_fixed(design, params)` turns the float design of plant_sim.control.estimator (its matrices
scaled to counts by `estimator.scaled`) into the integers of `est_config_t` (firmware/core/est.h);
`write_header(params, path)` writes them as the C initialiser `EST_CONFIG_INIT`. The same dict
drives the bit-exact golden model (plant_sim.control.est_golden).

Formats (est.h): de-lag c = p/(1-p), C, D, H in Q4.28; M Q6.26; Phi - I (of x), Gam, E Q2.30;
kt, bt Q8.24 N per count; F0 Q16.16 N; Ap x pressure LSB Q16.16 N per count. The row-sum bounds
est_init checks are checked here first, with the offending row named.

CLI:  python -m plant_sim.control.est_header --params seed --header firmware/generated/est_config.h
"""
from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from plant_sim import console
from plant_sim.control.estimator import (ESTIMATOR_FILE, N_Z, STATES, EstimatorError, count_scales,
                                         estimator_design, scaled)
from plant_sim.physics.params import Params, load_params

N_Y = 3
N_X = 4          # the LQR's state: the part of z the prediction propagates
FRAC = {"delag": 28, "c": 28, "m": 26, "phi": 30, "lift": 24, "q16": 16}
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1
ROW_LIM = 1 << 31      # est.c EST_ROW_LIM: row sums of |raw coefficients| stay below it
LIFT_LIM = 1 << 30     # est.c EST_LIFT_LIM: |kt| + 2 |bt|


class EstHeaderError(ValueError):
    """The design cannot be represented in the core's fixed-point formats."""


def _q(value: float, frac: int, name: str) -> int:
    v = int(round(float(value) * (1 << frac)))
    if not INT32_MIN <= v <= INT32_MAX:
        raise EstHeaderError(f"{name} = {float(value):.6g} does not fit Q{32 - frac}.{frac}")
    return v


def _qm(X: Any, frac: int, name: str) -> list:
    a = np.asarray(X, float)
    if a.ndim == 1:
        return [_q(v, frac, f"{name}[{i}]") for i, v in enumerate(a)]
    return [[_q(v, frac, f"{name}[{i}][{j}]") for j, v in enumerate(row)] for i, row in enumerate(a)]


def _check_rows(name: str, rows: Sequence[Sequence[int]]) -> None:
    for i, r in enumerate(rows):
        s = sum(abs(v) for v in r)
        if s >= ROW_LIM:
            raise EstHeaderError(f"{name} row {i}: sum of |coefficients| {s / ROW_LIM:.3f} x 2^31 "
                                 "could overflow the core's accumulator")


def _check_structure(mats: Mapping[str, Any]) -> None:
    """The structure est.c relies on (est.h): b_s, b_u, f0 random walks, w white, f0 acting on x
    as the force does, neither the biases nor w in x's dynamics."""
    P, G, E = (np.asarray(mats[k], float) for k in ("Phi - I", "Gam", "E"))
    walks, w = [STATES.index(n) for n in ("b_s", "b_u", "f0")], STATES.index("w")
    f0 = STATES.index("f0")
    w_row = np.zeros(N_Z)
    w_row[w] = -1.0
    checks = {
        "b_s, b_u, f0 predicted unchanged (rows of Phi - I zero, no Gam / E)":
            not P[walks].any() and not G[N_X:].any() and not E[N_X:].any(),
        "w predicted 0 (its row of Phi - I is -1 on the diagonal only)": np.array_equal(P[w], w_row),
        "b_s, b_u, w outside x's dynamics (their columns of Phi - I zero for x)":
            not P[:N_X, [STATES.index("b_s"), STATES.index("b_u"), w]].any(),
        "f0 acts on x as the force does (its column of Phi is Gam)": np.array_equal(P[:N_X, f0], G[:N_X]),
    }
    bad = [k for k, ok in checks.items() if not ok]
    if bad:
        raise EstHeaderError("the design lacks the structure the core relies on: " + "; ".join(bad))


def to_fixed(design: Mapping[str, Any], params: Params) -> dict[str, Any]:
    """est_config_t's fields as Python ints (nested lists for the arrays)."""
    if len(STATES) != N_Z or np.asarray(design["C"]).shape != (N_Y, N_Z):
        raise EstHeaderError(f"the core holds {N_Z} states and {N_Y} measurements; the design has "
                             f"{np.asarray(design['C']).shape}")
    zs, _ = count_scales(params)
    if zs[STATES.index("w")] != zs[STATES.index("x4")]:
        raise EstHeaderError("the core's lift term bt (x4 - w) needs w in x4's counts")
    mats = scaled(dict(design), params)
    _check_structure(mats)
    delag = [p / (1.0 - p) for p in design["lag_poles"]]
    fx: dict[str, Any] = {
        "delag_q28": _qm(delag, FRAC["delag"], "delag"),
        "c_q28": _qm(mats["C"], FRAC["c"], "C"),
        "d_q28": _qm(mats["D"], FRAC["c"], "D"),
        "h_q28": _qm(mats["H"], FRAC["c"], "H"),
        "m_q26": _qm(mats["M"], FRAC["m"], "M"),
        "phi_q30": _qm(np.asarray(mats["Phi - I"])[:N_X, :N_X], FRAC["phi"], "Phi - I"),
        "gam_q30": _qm(mats["Gam"][:N_X], FRAC["phi"], "Gam"),
        "e_q30": _qm(mats["E"][:N_X], FRAC["phi"], "E"),
        "kt_q24": _q(design["kt"] * zs[STATES.index("x3")], FRAC["lift"], "kt"),
        "bt_q24": _q(design["bt"] * zs[STATES.index("x4")], FRAC["lift"], "bt"),
        "f0_static_n": _q(design["F0"], FRAC["q16"], "F0"),
        "ap_lsb_q16": _q(params.actuator.Ap * params.strut_sensors.pressure_lsb, FRAC["q16"], "Ap x pressure LSB"),
        "lift_off": bool(design["lift_off"]),
    }
    if min(fx["delag_q28"]) < 0:
        raise EstHeaderError(f"de-lag coefficients must be >= 0, got {delag}")
    _check_rows("C | D", [c + [d] for c, d in zip(fx["c_q28"], fx["d_q28"])])
    _check_rows("M", fx["m_q26"])
    _check_rows("Phi - I | Gam | Gam", [p + [g, g] for p, g in zip(fx["phi_q30"], fx["gam_q30"])])
    if abs(fx["kt_q24"]) + 2 * abs(fx["bt_q24"]) >= LIFT_LIM:
        raise EstHeaderError(f"kt + 2 bt = {(abs(fx['kt_q24']) + 2 * abs(fx['bt_q24'])) / 2 ** 24:.4g} "
                             "N per count: at most 64 fits the lift-off accumulator")
    if fx["f0_static_n"] < 0:
        raise EstHeaderError(f"static tyre load F0 = {design['F0']} N must be >= 0")
    return fx


def _c_array(v: Any) -> str:
    if isinstance(v[0], list):
        return "{ " + ", ".join(_c_array(r) for r in v) + " }"
    return "{ " + ", ".join(str(int(x)) for x in v) + " }"


def c_fields(fx: Mapping[str, Any]) -> list[tuple[str, str]]:
    """(field, C initialiser) of est_config_t for to_fixed's dict, in declaration order (the
    ctl_config.h of plant_sim.control.header embeds them as ecu_config_t.est)."""
    return [(k, _c_array(v) if isinstance(v, list) else ("true" if v is True else "false" if v is False else str(v)))
            for k, v in fx.items()]


def render(design: Mapping[str, Any], params: Params, source: str = str(ESTIMATOR_FILE)) -> str:
    fx = to_fixed(design, params)
    fields = c_fields(fx)
    body = " \\\n".join(f"    .{k} = {v}," for k, v in fields)
    return f"""/*
 * est_config.h - GENERATED by plant_sim/control/est_header.py from plant_sim.control.estimator
 * (parameter set '{params.name}', {Path(source).name}: {', '.join(f'{k} {v}' for k, v in design['design'].items())}).
 * Do not edit; `make` regenerates it.
 *
 * est_config_t of firmware/core/est.h. States {', '.join(STATES)} in Q16.16 counts.
 * Formats: delag, C, D, H Q4.28; M Q6.26; Phi - I, Gam, E Q2.30; kt, bt Q8.24 N per count;
 * f0_static_n Q16.16 N; ap_lsb_q16 Q16.16 N per pressure count.
 * Design: error-dynamics spectral radius {design['spectral_radius']:.7f}, lift_off {str(fx['lift_off']).lower()}.
 */
#ifndef EST_CONFIG_H
#define EST_CONFIG_H

#include "est.h"

#define EST_PARAMS_NAME "{params.name}"

#define EST_CONFIG_INIT {{ \\
{body} \\
}}

#endif /* EST_CONFIG_H */
"""


def write_header(params: Params, path: str | Path, estimator: str | Path = ESTIMATOR_FILE) -> None:
    design = estimator_design(params, path=estimator)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(render(design, params, str(estimator)))


CLI_ERRORS: tuple[type[Exception], ...] = (EstHeaderError, EstimatorError, *console.USER_ERRORS)


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="python -m plant_sim.control.est_header",
                                description="fixed-point estimator header (est_config.h)")
    ap.add_argument("--params", default="seed", help="parameter set name or TOML path")
    ap.add_argument("--estimator", default=str(ESTIMATOR_FILE), help="estimator.toml to use")
    ap.add_argument("--header", metavar="PATH", required=True, help="the header to write")
    a = ap.parse_args(argv)
    try:
        write_header(load_params(a.params), a.header, a.estimator)
    except CLI_ERRORS as e:
        return console.fail("est_header", e)
    return 0


if __name__ == "__main__":
    sys.exit(main())
