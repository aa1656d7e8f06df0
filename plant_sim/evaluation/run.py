"""`make report` / `make report-ci`: the whole evaluation, written to results.json, report.md, PNGs.

    python -m plant_sim.evaluation --out build/report [--ci] [--sets seed,low_leak] [--cases N]
                                   [--jobs J] [--quiet]

Sections (each in results.json under its key): pi_tuning, nominal, sweep, limits, boundary, roads,
events, targets. Every number in docs/evaluation.md's tables comes from here. Progress on stderr.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from plant_sim.paths import ROOT

from plant_sim.control import design
from plant_sim.physics.params import load_params
from plant_sim.physics.roads import from_spec, iso8608
from . import limits, loops, uncertainty as U

FULL = dict(sets=("seed", "low_leak"), cases=200, sweep_s=3.0, probe_s=1.0, nominal_s=10.0,
            road_s=4.0, classes="ABCD", speeds=(10.0, 20.0, 30.0), road_seeds=(31, 32, 33), boundary_iters=10,
            pi_grid=9, pi_road_s=3.0)
CI = dict(sets=("seed", "low_leak"), cases=10, sweep_s=1.0, probe_s=0.6, nominal_s=2.0,
          road_s=1.0, classes="AD", speeds=(20.0,), road_seeds=(31,), boundary_iters=6, pi_grid=4, pi_road_s=1.0)
# Road seeds: which ones a choice was made on, and which ones only report (issue 11). Tuned on:
# 1 (the make-sim drive: force-loop tuning, controller.toml; LQR weights with 2 and 3,
# lqr_weights.toml), 3 (also the sweep road below), 4-6 (the LQR weight front,
# control/tuning/lqr_study.toml), 11 (PI tuning). The roads-and-speeds section reports on
# road_seeds, never used by any choice (31-33; make report-ci 31).
SWEEP_ROAD = "iso8608:C:20:{dur:g}:3"
BOUNDARY_TOL = 0.10
NOMINAL_ROAD = "iso8608:C:20:{dur:g}:1"
EVENT_ROADS = {"bump": "bump:0.05:2:10:{dur:g}:0.5", "pothole": "pothole:0.04:0.5:10:{dur:g}:0.5"}
ALL_LOOPS = ("passive", "lqr_ideal") + loops.LOOPS
SWEEP_LOOPS = loops.LOOPS + (loops.ROBUST, loops.ORACLE)
TRACK_KEYS = ("rms_force_error_reachable", "rms_force_error_reachable_rel", "reference_unreachable_share",
              "rms_force_error", "rms_force_error_rel", "rms_force_error_unclipped",
              "rms_force_error_undelayed", "rms_force_ref_clipped", "saturation_share",
              "valve_saturation_share", "hf_share", "unstable", "rms_valve_voltage", "detuned", "osc_persists")
RIDE_KEYS = ("rms_sprung_accel", "rms_wk_accel", "rms_susp_travel", "rms_tire_deflection",
             "max_abs_accel", "max_abs_tire_deflection", "max_abs_susp_travel", "sensor_clips",
             "plant_events")


def log(msg, quiet=False):
    if not quiet:
        sys.stderr.write(msg + "\n")
        sys.stderr.flush()


class Progress:
    def __init__(self, label, n, quiet=False):
        self.label, self.n, self.quiet, self.i = label, n, quiet, 0
        self.t0 = time.perf_counter()

    def tick(self, k=1):
        self.i += k
        if self.quiet:
            return
        tty = sys.stderr.isatty()
        step = max(1, self.n // 10)
        if not tty and self.i < self.n and (self.i // step) == ((self.i - k) // step):
            return                                  # logs: one line per ~10 %
        el = time.perf_counter() - self.t0
        eta = el / self.i * (self.n - self.i) if self.i else 0.0
        sys.stderr.write(f"{chr(13) if tty else ''}  {self.label}: {self.i}/{self.n}  {el:6.1f} s"
                         f"  (eta {eta:5.0f} s){'' if tty else chr(10)}")
        if tty and self.i >= self.n:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _clean(m):
    out = {}
    for k, v in m.items():
        if isinstance(v, (bool, np.bool_)):
            out[k] = bool(v)
        elif isinstance(v, (float, np.floating)):
            out[k] = float(v) if math.isfinite(v) else None
        elif isinstance(v, dict):
            out[k] = _clean(v)
        else:
            out[k] = v
    return out


# ------------------------------------------------------------------------------------ workers
_CTX = {}


def _ctx(pset):
    if pset not in _CTX:
        p = load_params(pset)
        _CTX[pset] = (p, design.controller_config(p))
    return _CTX[pset]


def _case_job(args):
    """One Monte Carlo case: the three force loops on the sweep road + the stability probes."""
    pset, case, pi_gains, sweep_s, probe_s = args
    p, cfg = _ctx(pset)
    pt = U.perturb(p, case)
    road = from_spec(SWEEP_ROAD.format(dur=sweep_s))
    d = case["extra_delay"]
    out = dict(case=case, predict=U.predict_cfg(pt.actuator, cfg, d),
               predict_no_delay=U.predict_cfg(pt.actuator, cfg, 0), loops={})
    gam, phi = U.plant_gain(pt.actuator)
    out["gamma_eff_N_per_V"] = gam / (1.0 + phi)
    out["inside_declared_range"] = bool(gam / (1.0 + phi) <= cfg["gamma_max_N_per_V"])
    for loop in SWEEP_LOOPS:
        cfg_loop = limits.oracle_config(cfg, p.actuator, pt.actuator) if loop == loops.ORACLE else cfg
        res = loops.drive(pt, road, loop, cfg_loop, variant=pset, pi_gains=pi_gains,
                          sensor_seed=case["sensor_seed"], extra_delay=d)
        m = loops.run_metrics(pt, res)
        if loop in ("tdc", "pi", loops.ROBUST):
            pr = loops.probe(pt, loop, cfg, variant=pset, pi_gains=pi_gains, extra_delay=d,
                             duration=probe_s, sensor_seed=case["sensor_seed"])
            m["probe"] = pr
            m["unstable"] = bool(pr["unstable"] or m.get("unstable", False))
        if loop == "tdc":    # the bare law (monitor off), which the stability prediction is about
            m["probe_bare"] = loops.probe(pt, loop, cfg, variant=f"{pset}--bare", extra_delay=d,
                                          duration=probe_s, sensor_seed=case["sensor_seed"])
        out["loops"][loop] = _clean({k: m.get(k) for k in TRACK_KEYS + RIDE_KEYS
                                     + ("probe", "probe_bare", "diverged")})
    return out


def _drive_job(args):
    pset, road_spec, loop, pi_gains, extra = args
    p, cfg = _ctx(pset)
    road = from_spec(road_spec)
    res = loops.drive(p, road, loop, cfg, variant=pset, pi_gains=pi_gains)
    m = loops.run_metrics(p, res)
    keep = res if extra else None
    return _clean({k: m.get(k) for k in TRACK_KEYS + RIDE_KEYS if k in m}), keep


def _map(fn, jobs, items, prog):
    if jobs <= 1:
        for it in items:
            r = fn(it)
            prog.tick()
            yield r
        return
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        for r in ex.map(fn, items, chunksize=1):
            prog.tick()
            yield r


# ------------------------------------------------------------------------------------ sections
def pi_tuning(pset, opts, quiet):
    from plant_sim.control.pi_loop import tune
    p, cfg = _ctx(pset)
    log(f"[{pset}] PI tuning on the nominal plant", quiet)
    t = tune(p, cfg, road_spec=f"iso8608:C:20:{opts['pi_road_s']:g}:11", grid=opts["pi_grid"],
             refine=opts["pi_grid"] >= 6, progress=(not quiet) and sys.stderr.isatty())
    t["poles"] = [[c.real, c.imag] for c in t["poles"]]
    return t


def nominal(pset, opts, pi_gains, jobs, quiet):
    spec = NOMINAL_ROAD.format(dur=opts["nominal_s"])
    lps = ALL_LOOPS + (loops.ROBUST,)
    prog = Progress(f"[{pset}] nominal drives {spec}", len(lps), quiet)
    items = [(pset, spec, loop, pi_gains, True) for loop in lps]
    out, traces = {}, {}
    for loop, (m, res) in zip(lps, _map(_drive_job, jobs, items, prog)):
        out[loop] = m
        traces[loop] = res
    return dict(road=spec, runs=out), traces


def sweep(pset, opts, pi_gains, jobs, quiet, cases=None):
    cases = cases if cases is not None else U.sample_cases(opts["cases"])
    prog = Progress(f"[{pset}] uncertainty sweep ({len(cases)} cases x {len(SWEEP_LOOPS)} loops)",
                    len(cases), quiet)
    items = [(pset, c, pi_gains, opts["sweep_s"], opts["probe_s"]) for c in cases]
    results = list(_map(_case_job, jobs, items, prog))
    # the nominal case on the same road, for the "<= 2x nominal" target
    nom = _case_job((pset, dict(U.NOMINAL), pi_gains, opts["sweep_s"], opts["probe_s"]))
    return dict(road=SWEEP_ROAD.format(dur=opts["sweep_s"]), nominal=nom, cases=results,
                stats=sweep_stats(nom, results))


def _pct(v, q):
    v = [x if x is not None else math.inf for x in v]
    return float(np.percentile(v, q)) if v else None


def bare_unstable(case_result) -> bool:
    """The probe of the bare TDC law (monitor off) in one case: what the prediction is about."""
    t = case_result["loops"]["tdc"]
    return bool((t.get("probe_bare") or {}).get("unstable", t.get("unstable")))


def went_passive(loop_result) -> bool:
    """The ECU latched OSC_PERSISTS (valve ramped to 0 V) in the road drive or the probe."""
    return bool(loop_result.get("osc_persists") or (loop_result.get("probe") or {}).get("osc_persists"))


def sweep_stats(nom, results):
    st = {}
    subsets = {
        "all": lambda r: True,
        "no_extra_delay": lambda r: r["case"]["extra_delay"] == 0,
        "inside_declared_range": lambda r: r["inside_declared_range"],
        "inside_declared_range_no_extra_delay": lambda r: r["inside_declared_range"] and r["case"]["extra_delay"] == 0,
        "inside_declared_range_extra_delay": lambda r: r["inside_declared_range"] and r["case"]["extra_delay"] == 1,
        "predicted_stable": lambda r: r["predict"]["predicted_stable"],
    }
    for loop in sorted({lp for r in results for lp in r["loops"]}, key=lambda x: SWEEP_LOOPS.index(x)):
        for subset, keep in subsets.items():
            rs = [r for r in results if keep(r)]
            e = [r["loops"][loop].get(loops.TRACK_KEY) for r in rs]
            d = dict(n=len(rs), nominal=nom["loops"][loop].get(loops.TRACK_KEY),
                     nominal_rel=nom["loops"][loop].get(loops.TRACK_REL_KEY))
            for q in (5, 50, 95):
                d[f"p{q}"] = _pct(e, q)
            d["p95_over_nominal"] = (d["p95"] / d["nominal"]) if d["p95"] not in (None, math.inf) and math.isfinite(d["p95"]) else None
            d["unstable"] = int(sum(bool(r["loops"][loop].get("unstable")) for r in rs))
            d["detuned"] = int(sum(bool(r["loops"][loop].get("detuned")) for r in rs))
            d["passive"] = int(sum(went_passive(r["loops"][loop]) for r in rs))
            for key in ("rms_sprung_accel", "rms_tire_deflection", "saturation_share", "rms_wk_accel",
                        loops.TRACK_REL_KEY, "reference_unreachable_share", "rms_force_error_unclipped"):
                vals = [r["loops"][loop].get(key) for r in rs]
                d[f"{key}_p50"] = _pct(vals, 50)
                d[f"{key}_p95"] = _pct(vals, 95)
            st.setdefault(loop, {})[subset] = d
    # prediction vs probe (TDC)
    st["inside_declared_range_unstable_by_delay"] = {
        str(d): int(sum(bool(r["loops"]["tdc"].get("unstable")) for r in results
                        if r["inside_declared_range"] and r["case"]["extra_delay"] == d)) for d in (0, 1)}
    st["inside_declared_range_unstable_written_condition_holds"] = int(sum(
        bare_unstable(r) and r["predict_no_delay"]["predicted_stable"]
        for r in results if r["inside_declared_range"]))
    conf = dict(tp=0, tn=0, fp=0, fn=0)
    for r in results:
        pu = not r["predict"]["predicted_stable"]
        eu = bare_unstable(r)
        conf[("t" if pu == eu else "f") + ("p" if eu else "n")] += 1
    st["tdc_prediction_vs_probe"] = conf
    st["tdc_predicted_unstable_share"] = float(np.mean([not r["predict"]["predicted_stable"]
                                                        for r in results])) if results else None
    return st


def boundary(pset, opts, quiet):
    """The instability boundary of the bare TDC law (fixed-point core, controller nominal, the
    oscillation monitor off) in the plant gain: bisection on the flow-gain factor (valve kv x f, everything else nominal), and on the
    leakage factor, with 0 and 1 extra sample of delay; beside it the formula's boundary."""
    p, cfg = _ctx(pset)
    g, te, ph = U.law(cfg)
    out = {}
    sweeps = [("flow_gain_factor", 0), ("flow_gain_factor", 1), ("leakage_factor", 0)]
    prog = Progress(f"[{pset}] instability boundary (bisection, {opts['boundary_iters']} steps each)",
                    len(sweeps) * opts["boundary_iters"], quiet)
    for key, d in sweeps:
        def pred_rho(f):
            return U.predict_cfg(U.perturb(p, dict(U.NOMINAL, **{key: f})).actuator, cfg, d)["spectral_radius"]
        # formula: the factor where the predicted spectral radius crosses 1. Instability lies at
        # high flow gain / low leakage: walk from the nominal plant (factor 1) in 5 % steps towards
        # the unstable side (or, if the nominal plant is already beyond the bound, towards the
        # stable side) until the prediction changes, then bisect. (At vanishing plant gain the
        # roots approach the integrator's z = 1, so the walk never starts from there.)
        up = 1.05 if key == "flow_gain_factor" else 1 / 1.05
        f0 = 1.0
        st0 = pred_rho(f0) < 1.0
        step_ = up if st0 else 1.0 / up
        f1 = f0
        for _ in range(200):
            f1 = f0 * step_
            if (pred_rho(f1) < 1.0) != st0:
                break
            f0 = f1
        else:
            out[f"{key}_d{d}"] = dict(formula=None, measured=None, delay=d, parameter=key,
                                      note="no crossing of the bound within x/ 17000 of nominal")
            prog.tick(opts["boundary_iters"])
            continue
        a, b = (f0, f1) if st0 else (f1, f0)      # a: predicted stable, b: predicted unstable
        for _ in range(50):
            m = math.sqrt(a * b)
            if pred_rho(m) < 1.0:
                a = m
            else:
                b = m
        f_formula = math.sqrt(a * b)
        nominal_side = "stable" if pred_rho(1.0) < 1.0 else "UNSTABLE (nominal plant already beyond the bound)"
        # measured: bisection with the probe on the real core, in a bracket widened from x/1.5
        # around the formula's value until the probe is stable at one end and unstable at the other
        sgn = 1.0 if key == "flow_gain_factor" else -1.0      # direction of instability in log f
        a = b = None
        for w in (1.5, 2.25, 3.4):
            lo_f, hi_f = f_formula * w ** (-sgn), f_formula * w ** sgn
            if not _probe_unstable(p, cfg, key, lo_f, d, pset) and _probe_unstable(p, cfg, key, hi_f, d, pset):
                a, b = lo_f, hi_f
                break
        if a is None:
            out[f"{key}_d{d}"] = dict(formula=f_formula, measured=None, delay=d, parameter=key,
                                      nominal_plant=nominal_side,
                                      note="the probe did not bracket a boundary within x/3.4 of the formula "
                                           "(stable on both sides or unstable on both: another loop limits)")
            prog.tick(opts["boundary_iters"])
            continue
        for _ in range(opts["boundary_iters"]):
            m = math.sqrt(a * b)
            if _probe_unstable(p, cfg, key, m, d, pset):
                b = m
            else:
                a = m
            prog.tick()
        f_meas = math.sqrt(a * b)
        pa = U.perturb(p, dict(U.NOMINAL, **{key: f_formula})).actuator
        gam, phi = U.plant_gain(pa)
        # on the safe side: the formula calls the loop unstable before (in the direction of
        # instability: higher flow gain, lower leakage) the probe does
        safe = bool(f_meas >= f_formula) if key == "flow_gain_factor" else bool(f_meas <= f_formula)
        out[f"{key}_d{d}"] = dict(
            formula=f_formula, measured=f_meas, measured_bracket=[a, b],
            rel_diff=f_meas / f_formula - 1.0, delay=d, parameter=key, formula_on_safe_side=safe,
            gamma_at_formula_N_per_V=gam, phi_at_formula=phi, kappa_critical=gam * g,
            kappa_critical_theory=U.kappa_critical(phi, te, d, ph), nominal_plant=nominal_side,
            nominal_kappa=U.predict_cfg(p.actuator, cfg, d)["kappa"])
    out["declared_gamma_max_N_per_V"] = cfg["gamma_max_N_per_V"]
    out["g_V_per_N"] = g
    out["phi_hat"] = ph
    out["gamma_eff_critical_N_per_V"] = 2.0 / (g * (2.0 * ph + te))
    return out


def _probe_unstable(p, cfg, key, f, d, pset, duration=1.5):
    """The probe on the bare law (oscillation monitor off: variants.bare), which the written
    condition is about; with the monitor on, the loop de-tunes itself instead."""
    pt = U.perturb(p, dict(U.NOMINAL, **{key: f}))
    return loops.probe(pt, "tdc", cfg, variant=f"{pset}--bare", extra_delay=d,
                       duration=duration)["unstable"]


def roads(pset, opts, pi_gains, jobs, quiet):
    specs = [f"iso8608:{c}:{v:g}:{opts['road_s']:g}:{sd}" for c in opts["classes"] for v in opts["speeds"]
             for sd in opts.get("road_seeds", (5,))]
    specs += [s.format(dur=max(2.0, opts["road_s"])) for s in EVENT_ROADS.values()]
    items = [(pset, s, loop, pi_gains, False) for s in specs for loop in ALL_LOOPS]
    prog = Progress(f"[{pset}] roads and speeds ({len(specs)} roads x {len(ALL_LOOPS)} loops)",
                    len(items), quiet)
    out = {}
    for (ps, s, loop, _, _), (m, _) in zip(items, _map(_drive_job, jobs, items, prog)):
        out.setdefault(s, {})[loop] = m
    return out


# ------------------------------------------------------------------------------------ targets
def _le2x(p95, nominal):
    return bool(p95 is not None and nominal is not None and math.isfinite(p95) and p95 <= 2.0 * nominal)


def targets(results):
    t = {}
    for pset, r in results["sets"].items():
        st = r["sweep"]["stats"]
        ol, pi = st["open_loop"], st["pi"]
        tdc = st["tdc"]
        d = {}
        for subset in ("all", "no_extra_delay", "inside_declared_range", "inside_declared_range_no_extra_delay",
                       "robust_all", "oracle_no_extra_delay"):
            if subset == "robust_all":
                a, o, q = st[loops.ROBUST]["all"], ol["all"], pi["all"]
            elif subset == "oracle_no_extra_delay":
                if loops.ORACLE not in st:
                    continue
                a, o, q = st[loops.ORACLE]["no_extra_delay"], ol["no_extra_delay"], pi["no_extra_delay"]
            else:
                a, o, q = tdc[subset], ol[subset], pi[subset]
            p95 = a["p95"]
            fin = p95 is not None and math.isfinite(p95)
            d[subset] = dict(
                n=a["n"],
                tdc_p95=p95, tdc_nominal=a["nominal"], open_loop_p95=o["p95"], pi_p95=q["p95"],
                p95_le_2x_nominal=_le2x(p95, a["nominal"]),
                # the same with the error as a share of the reachable reference's RMS
                tdc_p95_rel=a.get(f"{loops.TRACK_REL_KEY}_p95"), tdc_nominal_rel=a.get("nominal_rel"),
                p95_rel_le_2x_nominal_rel=_le2x(a.get(f"{loops.TRACK_REL_KEY}_p95"), a.get("nominal_rel")),
                p95_le_half_open_loop=bool(fin and o["p95"] is not None and p95 <= 0.5 * o["p95"]),
                p95_lt_pi=bool(fin and q["p95"] is not None and p95 < q["p95"]),
                tdc_unstable_cases=a["unstable"], tdc_passive_cases=a.get("passive"))
        b = r["boundary"]
        bf = b.get("flow_gain_factor_d0", {})
        d["no_instability_inside_declared_range"] = tdc["inside_declared_range"]["unstable"] == 0
        d["no_instability_inside_declared_range_no_extra_delay"] = (
            tdc["inside_declared_range_no_extra_delay"]["unstable"] == 0)
        d["no_failsafe_inside_declared_range"] = tdc["inside_declared_range"].get("passive") == 0
        d["every_instability_predicted"] = st["tdc_prediction_vs_probe"]["fp"] == 0
        # tolerance 10 %: the one-period model leaves out the piston-velocity coupling through the
        # masses and the orifice slope away from null (measured: the formula is 0.5-6 % conservative)
        d["boundary_tolerance"] = BOUNDARY_TOL
        d["boundary_matches_formula"] = bool(bf.get("rel_diff") is not None and abs(bf["rel_diff"]) <= BOUNDARY_TOL)
        d["boundary_rel_diff"] = bf.get("rel_diff")
        # the written condition (no extra delay) on the safe side of every measured boundary
        safe = [v.get("formula_on_safe_side") for v in b.values()
                if isinstance(v, dict) and v.get("delay") == 0 and v.get("measured") is not None]
        d["formula_on_safe_side"] = bool(safe) and all(bool(x) for x in safe)
        d["formula_not_safe_at"] = sorted(k for k, v in b.items() if isinstance(v, dict) and v.get("delay") == 0
                                          and v.get("formula_on_safe_side") is False)
        # the monitor must stay out of the way of a healthy actuator: no trip on any road drive of
        # the nominal plant (the sweep's trips are the actuators it is there for)
        drives = dict(r["roads"], **{f"nominal drive {r['nominal']['road']}": r["nominal"]["runs"]})
        d["monitor_road_drives"] = len(drives)
        d["monitor_tripped_on_roads"] = sorted(s for s, m in drives.items() if m["tdc"].get("detuned"))
        d["monitor_quiet_on_nominal_roads"] = not d["monitor_tripped_on_roads"]
        t[pset] = d
    return t


# ------------------------------------------------------------------------------------ main
def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m plant_sim.evaluation", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="build/report")
    ap.add_argument("--ci", action="store_true", help="short form (CI): fewer cases, shorter drives")
    ap.add_argument("--sets", help="comma-separated parameter sets (default: seed,low_leak)")
    ap.add_argument("--cases", type=int, help="Monte Carlo cases per set")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--rerender", action="store_true",
                    help="recompute statistics, targets and report.md from OUT/results.json (no drives)")
    ap.add_argument("--doc", action="append", default=[],
                    help="with --rerender: also rewrite the generated blocks of this Markdown file "
                         "(docs/evaluation.md, README.md; repeatable)")
    a = ap.parse_args(argv)
    if a.rerender:
        return rerender(Path(a.out), a.doc)
    opts = dict(CI if a.ci else FULL)
    if a.sets:
        opts["sets"] = tuple(s for s in a.sets.split(",") if s)
    if a.cases:
        opts["cases"] = a.cases
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    from plant_sim.control import fxcore
    from . import variants
    robust_info = {}
    for pset in opts["sets"]:
        fxcore.build(pset)          # before any worker starts
        name, _, robust_info[pset] = variants.robust(pset)
        fxcore.build(name)
        fxcore.build(variants.bare(pset))
    log(f"evaluation ({'CI short form' if a.ci else 'full form'}): sets {', '.join(opts['sets'])}, "
        f"{opts['cases']} cases each, jobs={a.jobs} -> {out}", a.quiet)
    results = dict(git=_git_state(), form="ci" if a.ci else "full", options={k: (list(v) if isinstance(v, tuple) else v)
                                                           for k, v in opts.items()}, sets={})
    traces = {}
    for pset in opts["sets"]:
        p, cfg = _ctx(pset)
        r = dict(controller={k: cfg[k] for k in design.CONFIG_KEYS}, design=cfg["design"],
                 robust_variant=robust_info[pset])
        r["pi_tuning"] = pi_tuning(pset, opts, a.quiet)
        pi_gains = (r["pi_tuning"]["kp_V_per_N"], r["pi_tuning"]["ki_V_per_Ns"])
        r["nominal"], traces[pset] = nominal(pset, opts, pi_gains, a.jobs, a.quiet)
        r["sweep"] = sweep(pset, opts, pi_gains, a.jobs, a.quiet)
        r["limits"] = limits.limits(p.actuator, r["nominal"], traces[pset], r["sweep"])
        r["boundary"] = boundary(pset, opts, a.quiet)
        r["roads"] = roads(pset, opts, pi_gains, a.jobs, a.quiet)
        results["sets"][pset] = r
    results["targets"] = targets(results)
    results["runtime_s"] = time.perf_counter() - t0
    figs = []
    if not a.no_figures:
        from . import report
        log("figures", a.quiet)
        figs = report.figures(out, results, traces)
    results["figures"] = [f.name for f in figs]
    results["runtime_s"] = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps(results, indent=1, default=_json_default) + "\n")
    from . import report
    (out / "report.md").write_text(report.markdown(results))
    log(f"report: {out / 'report.md'}  results: {out / 'results.json'}  "
        f"({results['runtime_s']:.0f} s)", a.quiet)
    print(report.summary(results))
    return 0


def _git_state():
    """HEAD and the uncommitted files the evaluation depends on (so a report says what it ran)."""
    import subprocess
    root = ROOT
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                              text=True, timeout=10).stdout.strip()
        st = subprocess.run(["git", "status", "--porcelain", "--", "firmware/core", "plant_sim", "dbc"],
                            cwd=root, capture_output=True, text=True, timeout=10).stdout.splitlines()
    except (OSError, subprocess.SubprocessError):
        return dict(head=None, modified=None)
    return dict(head=head, modified=[ln[3:] for ln in st if not ln[3:].startswith("plant_sim/evaluation")])


def rerender(out, docs=()):
    from . import report
    results = json.loads((out / "results.json").read_text())
    for r in results["sets"].values():
        r["sweep"]["stats"] = sweep_stats(r["sweep"]["nominal"], r["sweep"]["cases"])
    results["targets"] = targets(results)
    (out / "results.json").write_text(json.dumps(results, indent=1, default=_json_default) + "\n")
    (out / "report.md").write_text(report.markdown(results))
    for doc in docs:
        report.write_doc(results, doc)
    print(report.summary(results))
    return 0


def _json_default(o):
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    if isinstance(o, complex):
        return [o.real, o.imag]
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))
