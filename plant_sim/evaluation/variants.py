"""Controller variants compiled into their own core library (build/fxcore/<set>--<tag>/).

`loop`: the shipped law with its mode scheduler off: the force loop (LQR + TDC + oscillation
monitor) on the active strut throughout, whose tracking and stability the sweep measures.

`bare`: the force loop with the oscillation monitor switched off too (max_halvings = 0): the law
the written stability condition and the instability boundary are about.

`robust`: the force loop from the same design procedure (plant_sim.control.design, plant_sim/control/tuning/controller.toml) with
B_hat scaled up until the discrete stability condition covers the WHOLE uncertainty box of the
sweep (its worst corner: leakage x0.1, flow gain x1.3, supply x1.2, bulk modulus x1.5, volume x0.5,
where the effective one-period gain gamma/(1+phi) = (b/a) tanh(aT/2) is largest), instead of the
range the nominal design declares. It shows what covering the box costs in tracking.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from plant_sim.control import design
from plant_sim.control.fxcore import FXCORE_DIR
from plant_sim.physics.params import Params, load_params
from . import uncertainty as U

BOX_CORNER = dict(leakage_factor=0.1, flow_gain_factor=1.3, supply_factor=1.2, beta_factor=1.5,
                  volume_factor=0.5)


def box_gamma_eff(params: Params) -> float:
    pc = U.perturb(params, dict(U.NOMINAL, **BOX_CORNER))
    gam, phi = U.plant_gain(pc.actuator)
    return gam / (1.0 + phi)


def _set_number(text: str, key: str, value: float | str) -> str:
    """controller.toml text with its one line `key = <number>` replaced."""
    new, n = re.subn(rf"^{key}\s*=\s*[0-9.eE+-]+", f"{key} = {value}", text, flags=re.M)
    if n != 1:
        raise RuntimeError(f"controller.toml: could not find the {key} line to replace")
    return new


def _scheduler_off(text: str, pset: str) -> str:
    """controller.toml text with the mode scheduler of `pset` switched off (its table's
    `enabled = true`); a set without a table already runs active throughout."""
    table = re.search(rf"^\[scheduler\.{re.escape(pset)}\]\s*$(.*?)(?=^\[|\Z)", text, flags=re.M | re.S)
    if table is None:
        return text
    body, n = re.subn(r"^enabled\s*=\s*true\b", "enabled = false", table.group(1), flags=re.M)
    if n != 1:
        raise RuntimeError(f"controller.toml: [scheduler.{pset}] has no `enabled = true` line")
    return text[:table.start(1)] + body + text[table.end(1):]


def _variant(pset: str, tag: str, text: str) -> tuple[str, Path]:
    """Write build/fxcore/<set>--<tag>/controller.toml with `text` (only when the content changes,
    removing the stale header and library). Returns (variant name, its controller.toml path)."""
    name = f"{pset}--{tag}"
    d = FXCORE_DIR / name
    d.mkdir(parents=True, exist_ok=True)
    path = d / "controller.toml"
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
        for stale in ("ctl_config.h", "libfxcore.so"):
            (d / stale).unlink(missing_ok=True)
    return name, path


def force_loop(pset: str) -> str:
    """The shipped law with the mode scheduler off: LQR + TDC + monitor on the bypass-closed strut
    all the time, the force loop whose tracking and stability the sweep measures (the shipped
    controller would ride passive where the valve cannot deliver and track nothing there):
    variant name `<set>--loop`."""
    return _variant(pset, "loop", _scheduler_off(design.CONTROLLER_FILE.read_text(), pset))[0]


def bare(pset: str) -> str:
    """The force loop with the oscillation monitor off too (the bare law the written stability
    condition is about): variant name `<set>--bare`."""
    text = _scheduler_off(design.CONTROLLER_FILE.read_text(), pset)
    return _variant(pset, "bare", _set_number(text, "max_halvings", 0))[0]


def robust(pset: str) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """(variant name, its float config, info) of `<set>--robust`."""
    p = load_params(pset)
    cfg = design.controller_config(p)
    geff = box_gamma_eff(p)
    factor = max(1.0, geff / cfg["gamma_max_N_per_V"])
    margin = cfg["design"]["bhat_margin"] * factor
    text = _scheduler_off(design.CONTROLLER_FILE.read_text(), pset)
    name, path = _variant(pset, "robust", _set_number(text, "bhat_margin", f"{margin:.6g}"))
    cfg_r = design.controller_config(p, controller_path=path)
    info = dict(variant=name, box_corner=BOX_CORNER, box_gamma_eff_N_per_V=geff,
                declared_gamma_max_N_per_V=cfg["gamma_max_N_per_V"], b_hat_factor=factor,
                bhat_margin=margin, g_V_per_N=cfg_r["tdc_gain_V_per_N"],
                nominal_g_V_per_N=cfg["tdc_gain_V_per_N"],
                nominal_kappa_true_plant=U.predict_cfg(p.actuator, cfg_r)["kappa"],
                box_margin=geff * cfg_r["tdc_gain_V_per_N"]
                * (2.0 * cfg_r.get("phi_hat", 1.0) + cfg_r["T_s"] / cfg_r["tau_e_s"]) / 2.0)
    assert math.isfinite(info["box_margin"])
    return name, cfg_r, info
