"""Sizing check before the drive: can this actuator deliver the LQR on this road?

    python -m plant_sim.control.sizing --params seed --road iso8608:C:20:10:1 [--json]

Analytic, no time simulation. The road is ISO 8608 (class, speed of the spec; duration and seed do
not enter): one-sided height PSD G(f) = Gd(f/v)/v over the standard's band (plant_sim.physics.
roads), up to the temporal Nyquist rate of the 1 kHz sample. The car is the linear quarter car
(plant_sim.physics.quarter_car), passive and with the ideal-force LQR fa = -K x of the design
(plant_sim.control.design.lqr_for). Per unit road height at frequency f its response H_x(f) gives
  * the piston velocity vrel = zs' - zu' and the LQR force F = -K x;
  * the valve flow that delivers F exactly (continuity, eq 6):
        q = Ap kas vrel + L F/Ap + V/(4 beta Ap) dF/dt      (piston + leakage + compressibility);
  * RMS values and the joint Gaussian of (q, F) from the spectra.
Against it:
  * valve capacity plant_sim.physics.actuator.valve_flow_capacity: kv ksv ka v_max sqrt(Ps -/+ Pl)
    at the load pressure Pl = F/Ap opposing the flow;
  * force authority: the design's force limit (min(v_max b/a, Ps Ap): +-v_max held against the
    leakage, or the supply pressure on the piston);
  * expected saturation share: P(q beyond the capacity at its own Pl), integrated exactly over the
    Gaussian (q given F is Gaussian), and P(|F| > force limit) = erfc(F_lim / (sqrt 2 sigma_F));
  * what would meet the ride target (tuning/sizing.toml: predicted saturation share <= 1 %): the
    valve-capacity factor (kq, i.e. ksv ka or a bigger valve, leaves the demand unchanged) and the
    piston areas Ap (the demand changes with Ap: piston flow ~ Ap, leakage and compressibility
    flow ~ 1/Ap; the volume V is kept) for which it holds, with the force limit Ps Ap too.
The passive path's bound (bypass_residual): the same linear passive car with the open bypass's
damping (plant_sim.physics.actuator.open_bypass_damping, valve at 0 V) added to bs, against the car
without an actuator: what the strut costs when it rides passive and the bypass carries the whole
piston flow. The flow-follow valve takes the flow within its capacity off the bypass, so a drive on
the passive path is expected at or below it (docs/control-law.md, "Passive roads").
What it leaves out: lift-off of the wheel (the linear tyre pulls), the orifice's pressure drop in
the demand itself (only in the capacity), the controller's own error and the feedback of a
saturated actuator on the car. tests/python/test_sizing.py measures how far that puts it from a
drive.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.special import erfc, ndtr

from plant_sim import console
from plant_sim.datafile import load_toml
from plant_sim.control import design
from plant_sim.paths import TUNING_DIR
from plant_sim.physics import roads
from plant_sim.physics.actuator import open_bypass_damping, valve_flow_capacity
from plant_sim.physics.params import Actuator, Params, load_params

SIZING_FILE = TUNING_DIR / "sizing.toml"


class SizingError(ValueError):
    """The sizing file or the road spec is unusable."""


@dataclass(frozen=True)
class SizingConfig:
    max_saturation_share: float
    frequency_points: int
    load_points: int
    load_sigmas: float
    valve_factor_range: tuple[float, float]
    piston_factor_range: tuple[float, float]
    piston_points: int


def _range(v: Sequence[float]) -> tuple[float, float]:
    lo, hi = (float(x) for x in v)      # a range is exactly [lo, hi] (else ValueError: bad value)
    return lo, hi


def load_config(path: Path = SIZING_FILE) -> SizingConfig:
    def build(d: dict[str, Any]) -> SizingConfig:
        t, m = d["target"], d["model"]
        return SizingConfig(float(t["max_saturation_share"]), int(m["frequency_points"]),
                            int(m["load_points"]), float(m["load_sigmas"]),
                            _range(m["valve_factor_range"]), _range(m["piston_factor_range"]),
                            int(m["piston_points"]))
    return load_toml(path, build, SizingError)


def parse_road(spec: str) -> tuple[str, float]:
    """(class, speed) of an 'iso8608:CLASS:SPEED[:...]' spec."""
    f = spec.strip().split(":")
    if len(f) < 3 or f[0] != "iso8608" or f[1].upper() not in roads.ISO8608_GD_N0:
        raise SizingError(f"road {spec!r}: the sizing check needs an ISO 8608 road, iso8608:CLASS:SPEED[:...]")
    try:
        v = float(f[2])
    except ValueError:
        raise SizingError(f"road {spec!r}: speed must be a number") from None
    if not v > 0.0:
        raise SizingError(f"road {spec!r}: speed must be > 0")
    return f[1].upper(), v


@dataclass(frozen=True)
class Spectra:
    """Per unit road height, at frequencies f (Hz) with one-sided road height PSD G (m^2/Hz)."""
    f: np.ndarray
    G: np.ndarray
    vrel: np.ndarray       # complex, (m/s)/m
    force: np.ndarray      # complex, N/m (LQR; zeros for the passive car)
    accel: np.ndarray      # complex, sprung acceleration zs'', (m/s^2)/m
    tyre: np.ndarray       # complex, tyre deflection x3, m/m

    def cov(self, a: np.ndarray, b: np.ndarray) -> float:
        return float(np.trapezoid(np.real(a * np.conj(b)) * self.G, self.f))


def spectra(params: Params, road_class: str, speed: float, K: npt.ArrayLike, cfg: SizingConfig,
            dt: float = roads.DEFAULT_DT) -> Spectra:
    f_lo = speed * roads.ISO8608_N_MIN
    f_hi = min(speed * roads.ISO8608_N_MAX, 0.5 / dt)
    f = np.logspace(math.log10(f_lo), math.log10(f_hi), cfg.frequency_points)
    G = roads.iso8608_psd(road_class, f / speed) / speed
    A, B, L = design._abl(params.vehicle)
    Kr = np.asarray(K, float).reshape(1, 4)
    Acl = A - B @ Kr
    w = 2.0 * math.pi * f
    X = np.empty((len(f), 4), complex)
    eye = np.eye(4)
    for i, wi in enumerate(w):
        X[i] = np.linalg.solve(1j * wi * eye - Acl, L[:, 0]) * (1j * wi)   # road velocity = jw height
    return Spectra(f=f, G=G, vrel=X[:, 1] - X[:, 3], force=-(X @ Kr[0]), accel=1j * w * X[:, 1],
                   tyre=X[:, 2])


def flow_demand(act: Actuator, sp: Spectra) -> np.ndarray:
    """Complex valve-flow demand per unit road height (m^3/s per m)."""
    jw = 2j * math.pi * sp.f
    return (act.Ap * act.kas * sp.vrel
            + (act.leakage / act.Ap + jw * act.V / (4.0 * act.beta * act.Ap)) * sp.force)


def saturation_share(act: Actuator, sp: Spectra, cfg: SizingConfig) -> float:
    """P(the demanded flow exceeds the valve's capacity at the load pressure it works against):
    q given F is Gaussian, integrated over F (quadrature over +-load_sigmas sigma_F)."""
    q = flow_demand(act, sp)
    sqq, sff, sqf = sp.cov(q, q), sp.cov(sp.force, sp.force), sp.cov(q, sp.force)
    if sff <= 0.0:                      # passive car: no force, Pl = 0
        cap = valve_flow_capacity(act, 0.0)
        return float(erfc(cap / math.sqrt(2.0 * sqq))) if sqq > 0 else 0.0
    sF = math.sqrt(sff)
    Fg = np.linspace(-cfg.load_sigmas * sF, cfg.load_sigmas * sF, cfg.load_points)
    wF = np.exp(-0.5 * (Fg / sF) ** 2)
    wF /= np.trapezoid(wF, Fg)
    mu = sqf / sff * Fg
    sc = math.sqrt(max(sqq - sqf * sqf / sff, 1e-300))
    Pl = Fg / act.Ap
    cap_pos = np.array([valve_flow_capacity(act, p) for p in Pl])     # q > 0 works against +Pl
    cap_neg = np.array([valve_flow_capacity(act, -p) for p in Pl])    # q < 0 against -Pl
    p = ndtr((mu - cap_pos) / sc) + ndtr((-cap_neg - mu) / sc)
    return float(np.trapezoid(p * wF, Fg))


def _rms(sp: Spectra, h: np.ndarray) -> float:
    return math.sqrt(max(sp.cov(h, h), 0.0))


def bypass_residual(params: Params, road_class: str, speed: float, cfg: SizingConfig) -> dict:
    """The passive path's bound on this road: RMS sprung acceleration and tyre deflection of the
    linear passive car with bs + open_bypass_damping against bs, as changes (fractions)."""
    c_b = open_bypass_damping(params.actuator, params.bypass)
    veh = dataclasses.replace(params.vehicle, bs=params.vehicle.bs + c_b)
    pas = spectra(params, road_class, speed, np.zeros(4), cfg)
    byp = spectra(dataclasses.replace(params, vehicle=veh), road_class, speed, np.zeros(4), cfg)
    return dict(bypass_damping_Nspm=c_b,
                accel_change=_rms(byp, byp.accel) / _rms(pas, pas.accel) - 1.0,
                tyre_change=_rms(byp, byp.tyre) / _rms(pas, pas.tyre) - 1.0)


def check(params: Params, road_spec: str, cfg: SizingConfig | None = None) -> dict:
    cfg = cfg or load_config()
    rc, v = parse_road(road_spec)
    act = params.actuator
    K, _ = design.lqr_for(params)
    f_lim = design.force_limit(act)
    lqr = spectra(params, rc, v, K, cfg)
    pas = spectra(params, rc, v, np.zeros(4), cfg)
    q = flow_demand(act, lqr)
    sF = _rms(lqr, lqr.force)
    share = saturation_share(act, lqr, cfg)
    force_share = float(erfc(f_lim / (math.sqrt(2.0) * sF))) if sF > 0 else 0.0
    out = dict(
        params=params.name, road=road_spec, road_class=rc, speed_mps=v,
        rms_vrel_passive_mps=_rms(pas, pas.vrel), rms_vrel_lqr_mps=_rms(lqr, lqr.vrel),
        rms_piston_flow_m3ps=_rms(lqr, act.Ap * act.kas * lqr.vrel),
        rms_flow_demand_m3ps=_rms(lqr, q),
        valve_capacity_m3ps=valve_flow_capacity(act, 0.0),
        rms_force_demand_N=sF, force_p99_N=2.5758293035489 * sF, force_limit_N=f_lim,
        force_relief_N=act.Ap * act.p_relief,
        predicted_saturation_share=share, predicted_force_limit_share=force_share,
        max_saturation_share=cfg.max_saturation_share)
    out["can_deliver"] = bool(share <= cfg.max_saturation_share and force_share <= cfg.max_saturation_share)
    out["valve_factor_needed"] = valve_factor(act, lqr, cfg)
    out["piston"] = piston_range(params, lqr, cfg)
    out["passive_path"] = bypass_residual(params, rc, v, cfg)
    return out


def valve_factor(act: Actuator, sp: Spectra, cfg: SizingConfig) -> float | None:
    """Smallest factor on the valve's capacity (kq) with the predicted share <= the target."""
    lo, hi = cfg.valve_factor_range
    share = lambda s: saturation_share(dataclasses.replace(act, kq=act.kq * s), sp, cfg)
    if share(hi) > cfg.max_saturation_share:
        return None
    if share(lo) <= cfg.max_saturation_share:
        return lo
    for _ in range(60):
        m = math.sqrt(lo * hi)
        lo, hi = (m, hi) if share(m) > cfg.max_saturation_share else (lo, m)
    return hi


def piston_range(params: Params, sp: Spectra, cfg: SizingConfig) -> dict:
    """Piston areas (V kept) with the predicted valve share and the share of the force demand
    beyond the force limit (design.force_limit at that area) both <= target; the area with the
    least valve saturation."""
    act = params.actuator
    lo, hi = cfg.piston_factor_range
    fac = np.logspace(math.log10(lo), math.log10(hi), cfg.piston_points)
    sF = _rms(sp, sp.force)
    rows = []
    for x in fac:
        a = dataclasses.replace(act, Ap=act.Ap * x)
        s = saturation_share(a, sp, cfg)
        fs = float(erfc(design.force_limit(a) / (math.sqrt(2.0) * sF))) if sF > 0 else 0.0
        rows.append((float(a.Ap), s, fs))
    ok = [r for r in rows if r[1] <= cfg.max_saturation_share and r[2] <= cfg.max_saturation_share]
    best = min(rows, key=lambda r: r[1])
    return dict(Ap_now_m2=act.Ap, Ap_best_m2=best[0], share_at_best=best[1],
                Ap_ok_min_m2=min(r[0] for r in ok) if ok else None,
                Ap_ok_max_m2=max(r[0] for r in ok) if ok else None)


def text(r: dict) -> str:
    pr = r["piston"]
    vf = r["valve_factor_needed"]
    lines = [
        f"sizing check: params={r['params']} road=ISO 8608 {r['road_class']} at {r['speed_mps']:g} m/s "
        f"(linear quarter car, ideal-force LQR demand, no time simulation)",
        f"  piston velocity RMS: passive {r['rms_vrel_passive_mps']:.3f} m/s, LQR {r['rms_vrel_lqr_mps']:.3f} m/s",
        f"  flow: piston Ap kas vrel {1e3 * r['rms_piston_flow_m3ps']:.3f} l/s RMS; demand with leakage and "
        f"compressibility {1e3 * r['rms_flow_demand_m3ps']:.3f} l/s RMS; valve capacity "
        f"{1e3 * r['valve_capacity_m3ps']:.3f} l/s at Pl = 0",
        f"  force: LQR demand {r['rms_force_demand_N']:.0f} N RMS (p99 {r['force_p99_N']:.0f} N) vs force limit "
        f"{r['force_limit_N']:.0f} N (relief {r['force_relief_N']:.0f} N)",
        f"  expected saturation: valve {100 * r['predicted_saturation_share']:.1f} % of periods, force limit "
        f"{100 * r['predicted_force_limit_share']:.1f} % (target <= {100 * r['max_saturation_share']:.1f} %)"
        f" -> {'CAN deliver' if r['can_deliver'] else 'can NOT deliver'}",
        "  to meet it: valve capacity x" + (f"{vf:.2f}" if vf is not None else " (none in range)")
        + f"; piston area now {1e4 * pr['Ap_now_m2']:.2f} cm^2, least saturation at {1e4 * pr['Ap_best_m2']:.2f} cm^2 "
        f"({100 * pr['share_at_best']:.1f} %)"
        + (f", target met for {1e4 * pr['Ap_ok_min_m2']:.2f}-{1e4 * pr['Ap_ok_max_m2']:.2f} cm^2"
           if pr["Ap_ok_min_m2"] is not None else ", no piston area in range meets it with this valve"),
        f"  passive path (bypass open, {r['passive_path']['bypass_damping_Nspm']:.1f} N s/m beside bs): at most "
        f"{100 * r['passive_path']['accel_change']:+.2f} % accel, {100 * r['passive_path']['tyre_change']:+.2f} % "
        "tyre vs passive",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim sizing", description=__doc__.split("\n")[0])
    ap.add_argument("--params", default="seed")
    ap.add_argument("--road", default="iso8608:C:20:10:1", help="iso8608:CLASS:SPEED[:DURATION:SEED]")
    ap.add_argument("--config", default=str(SIZING_FILE))
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    try:
        r = check(load_params(a.params), a.road, load_config(Path(a.config)))
    except (SizingError, design.DesignError, ValueError, OSError) as e:
        print(f"sizing: error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(r, indent=2) if a.json else text(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
