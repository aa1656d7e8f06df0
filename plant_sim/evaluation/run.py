"""`make report` / `make report-ci` / `make report FORM=large`: the whole evaluation, written to
results.json, report.md, PNGs.

    python -m plant_sim.evaluation --out build/report [--form ci|full|large] [--sets seed,low_leak]
                                   [--cases N] [--serial | --workers N | --scheduler tcp://host:8786]
                                   [--store DIR] [--quiet] [--no-figures]

Sections (each in results.json under its key): pi_tuning, nominal, sweep, limits, boundary, roads,
events, targets. Every number in docs/evaluation.md's tables comes from here. Progress on stderr.

Every independent job (a sweep case, a road drive, a PI candidate, a boundary probe) runs on a Dask
cluster (plant_sim.evaluation.cluster: a LocalCluster on every core unless --workers, --scheduler
or PLANT_SIM_SCHEDULER say otherwise; --serial runs them in this process) and goes through the
store (plant_sim.evaluation.store, default OUT/store): a killed run resumes where it was, and
the results do not depend on the number of workers or the order they finish in.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from plant_sim import console
from plant_sim.paths import ROOT
from plant_sim.control import design, fxcore
from plant_sim.control.pi_loop import tune
from plant_sim.physics.params import Params
from . import box, cluster, jobs, limits, loops, report, stats, store as S, uncertainty as U, variants

FULL = dict(sets=("seed", "low_leak"), cases=200, sweep_s=3.0, probe_s=1.0, nominal_s=10.0,
            road_s=4.0, classes="ABCD", speeds=(10.0, 20.0, 30.0), road_seeds=(31, 32, 33), boundary_iters=10,
            pi_grid=9, pi_road_s=3.0)
CI = dict(sets=("seed", "low_leak"), cases=10, sweep_s=1.0, probe_s=0.6, nominal_s=2.0,
          road_s=1.0, classes="AD", speeds=(20.0,), road_seeds=(31,), boundary_iters=6, pi_grid=4, pi_road_s=1.0)
# Certification form: the full form, with every box sample driven on every ISO 8608 class and speed
# of sweep_roads (2 sets x 420 samples x 4 classes x 3 speeds = 10,080 cases), on a road seed no
# choice was made on.
LARGE = dict(FULL, cases=420, sweep_roads=[[c, v] for c in "ABCD" for v in (10.0, 20.0, 30.0)],
             sweep_road_seed=31)
FORMS = {"ci": CI, "full": FULL, "large": LARGE}
# Road seeds: which ones a choice was made on, and which ones only report. Tuned on:
# 1 (the make-sim drive: force-loop tuning, controller.toml; LQR weights with 2 and 3,
# lqr_weights.toml), 3 (also the sweep road below), 4-6 (the LQR weight front,
# control/tuning/lqr_study.toml), 11 (PI tuning). The roads-and-speeds section reports on
# road_seeds, never used by any choice (31-33; make report-ci 31).
SWEEP_ROAD = "iso8608:C:20:{dur:g}:3"
BOUNDARY_TOL = 0.10
NOMINAL_ROAD = "iso8608:C:20:{dur:g}:1"
EVENT_ROADS = {"bump": "bump:0.05:2:10:{dur:g}:0.5", "pothole": "pothole:0.04:0.5:10:{dur:g}:0.5"}
ALL_LOOPS = ("passive", "lqr_ideal") + loops.LOOPS


class EvaluationError(ValueError):
    """A command-line value the evaluation cannot run with (named, with the good ones)."""


def log(msg: str, quiet: bool = False) -> None:
    if not quiet:
        sys.stderr.write(msg + "\n")
        sys.stderr.flush()


class Evaluation:
    """One run: options, the runner its jobs go through and the store keys' salt per set."""

    def __init__(self, opts: dict, runner: cluster.Runner, salts: dict[str, str], quiet: bool) -> None:
        self.opts, self.runner, self.salts, self.quiet = opts, runner, salts, quiet

    def job(self, fn: Callable[..., Any], pset: str, *args: Any) -> S.Job:
        args = (pset,) + args
        return S.Job(fn, args, S.job_key(fn.__name__, args, self.salts[pset]))

    def map(self, fn: Callable[..., Any], pset: str, arglist: Iterable[tuple[Any, ...]],
            label: str) -> list[Any]:
        return self.runner.map([self.job(fn, pset, *a) for a in arglist], label)


# ------------------------------------------------------------------------------------ sections
def pi_tuning(ev: Evaluation, pset: str) -> dict[str, Any]:
    p, cfg = jobs.ctx(pset)
    road = f"iso8608:C:20:{ev.opts['pi_road_s']:g}:11"

    def evaluate_many(_cfg: dict[str, Any], cands: list[tuple[float, float]]) -> list[float]:
        if len(cands) == 1:        # a refinement step: on the critical path
            return [ev.runner.run(ev.job(jobs.pi_candidate, pset, road, *cands[0]))]
        return ev.map(jobs.pi_candidate, pset, [(road, kp, ki) for kp, ki in cands],
                      f"[{pset}] PI tuning on the nominal plant")

    t = tune(p, evaluate_many, config=cfg, road_spec=road, grid=ev.opts["pi_grid"],
             refine=ev.opts["pi_grid"] >= 6)
    t["poles"] = [[c.real, c.imag] for c in t["poles"]]
    return t


def nominal(ev: Evaluation, pset: str,
            pi_gains: Sequence[float]) -> tuple[dict[str, Any], dict[str, dict[str, Any] | None]]:
    spec = NOMINAL_ROAD.format(dur=ev.opts["nominal_s"])
    lps = ALL_LOOPS + (loops.ROBUST, loops.FORCE_LOOP)
    res = ev.map(jobs.drive, pset, [(spec, loop, pi_gains, True) for loop in lps],
                 f"[{pset}] nominal drives {spec}")
    return dict(road=spec, runs={lp: m for lp, (m, _) in zip(lps, res)}), {lp: tr for lp, (_, tr) in zip(lps, res)}


def sweep_roads(opts: Mapping[str, Any]) -> list[str]:
    """The sweep's road specs: the one sweep road, or (certification form) every class x speed."""
    if "sweep_roads" not in opts:
        return [SWEEP_ROAD.format(dur=opts["sweep_s"])]
    return [f"iso8608:{c}:{v:g}:{opts['sweep_s']:g}:{opts['sweep_road_seed']}" for c, v in opts["sweep_roads"]]


def sweep(ev: Evaluation, pset: str, pi_gains: Sequence[float]) -> dict[str, Any]:
    o = ev.opts
    roads_ = sweep_roads(o)
    cases = [(c, r) for c in box.sample_cases(o["cases"]) for r in roads_]
    # the nominal case on the standard sweep road, for the "<= 2x nominal" target, goes first
    nom_road = SWEEP_ROAD.format(dur=o["sweep_s"])
    items = [(dict(U.NOMINAL), pi_gains, nom_road, o["probe_s"])]
    items += [(c, pi_gains, r, o["probe_s"]) for c, r in cases]
    res = ev.map(jobs.case, pset, items,
                 f"[{pset}] uncertainty sweep ({len(cases)} cases x {len(jobs.SWEEP_LOOPS)} loops)")
    nom, results = res[0], res[1:]
    return dict(road=nom_road if len(roads_) == 1 else roads_, nominal=nom, cases=results,
                stats=stats.sweep_stats(nom, results))


def boundary(ev: Evaluation, pset: str) -> dict[str, Any]:
    """The instability boundary of the bare TDC law (fixed-point core, controller nominal, the
    oscillation monitor off) in the plant gain: bisection on the flow-gain factor (valve kv x f,
    everything else nominal), and on the leakage factor, with 0 and 1 extra sample of delay; beside
    it the formula's boundary. The three bisections are independent and run side by side."""
    p, cfg = jobs.ctx(pset)
    g, te, ph = U.law(cfg)
    sweeps = [("flow_gain_factor", 0), ("flow_gain_factor", 1), ("leakage_factor", 0)]
    log(f"[{pset}] instability boundary (3 bisections side by side, {ev.opts['boundary_iters']} steps each)",
        ev.quiet)
    out: dict[str, Any] = dict(zip((f"{k}_d{d}" for k, d in sweeps),
                   ev.runner.concurrently(*[lambda k=k, d=d: _boundary_one(ev, pset, p, cfg, k, d)
                                            for k, d in sweeps])))
    out["declared_gamma_max_N_per_V"] = cfg["gamma_max_N_per_V"]
    out["g_V_per_N"] = g
    out["phi_hat"] = ph
    out["gamma_eff_critical_N_per_V"] = 2.0 / (g * (2.0 * ph + te))
    return out


def _boundary_one(ev: Evaluation, pset: str, p: Params, cfg: dict[str, Any], key: str,
                  d: int) -> dict[str, Any]:
    g, te, ph = U.law(cfg)

    def pred_rho(f: float) -> float:
        return U.predict_cfg(U.perturb(p, dict(U.NOMINAL, **{key: f})).actuator, cfg, d)["spectral_radius"]

    # a widened bracket's bisection comes back to the narrower bracket's ends (sqrt(f/2.25 f) =
    # f/1.5): each factor is probed once
    probed: dict[float, bool] = {}

    def unstable(*factors: float) -> list[bool]:
        new = [f for f in dict.fromkeys(factors) if f not in probed]
        if new:
            probed.update(zip(new, ev.runner.map([ev.job(jobs.boundary_probe, pset, key, f, d)
                                                  for f in new], priority=cluster.CHAIN_PRIORITY)))
        return [probed[f] for f in factors]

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
        return dict(formula=None, measured=None, delay=d, parameter=key,
                    note="no crossing of the bound within x/ 17000 of nominal")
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
    # (both ends of a bracket probed side by side)
    sgn = 1.0 if key == "flow_gain_factor" else -1.0      # direction of instability in log f
    bracket: tuple[float, float] | None = None
    for w in (1.5, 2.25, 3.4):
        lo_f, hi_f = f_formula * w ** (-sgn), f_formula * w ** sgn
        lo_u, hi_u = unstable(lo_f, hi_f)
        if not lo_u and hi_u:
            bracket = lo_f, hi_f
            break
    if bracket is None:
        return dict(formula=f_formula, measured=None, delay=d, parameter=key, nominal_plant=nominal_side,
                    note="the probe did not bracket a boundary within x/3.4 of the formula "
                         "(stable on both sides or unstable on both: another loop limits)")
    a, b = bracket
    for _ in range(ev.opts["boundary_iters"]):
        m = math.sqrt(a * b)
        if unstable(m)[0]:
            b = m
        else:
            a = m
    f_meas = math.sqrt(a * b)
    pa = U.perturb(p, dict(U.NOMINAL, **{key: f_formula})).actuator
    gam, phi = U.plant_gain(pa)
    # on the safe side: the formula calls the loop unstable before (in the direction of
    # instability: higher flow gain, lower leakage) the probe does
    safe = bool(f_meas >= f_formula) if key == "flow_gain_factor" else bool(f_meas <= f_formula)
    return dict(
        formula=f_formula, measured=f_meas, measured_bracket=[a, b],
        rel_diff=f_meas / f_formula - 1.0, delay=d, parameter=key, formula_on_safe_side=safe,
        gamma_at_formula_N_per_V=gam, phi_at_formula=phi, kappa_critical=gam * g,
        kappa_critical_theory=U.kappa_critical(phi, te, d, ph), nominal_plant=nominal_side,
        nominal_kappa=U.predict_cfg(p.actuator, cfg, d)["kappa"])


def roads(ev: Evaluation, pset: str, pi_gains: Sequence[float]) -> tuple[dict[str, dict[str, Any]],
                                                                        dict[str, dict[str, Any]]]:
    o = ev.opts
    specs = [f"iso8608:{c}:{v:g}:{o['road_s']:g}:{sd}" for c in o["classes"] for v in o["speeds"]
             for sd in o.get("road_seeds", (5,))]
    events = [s.format(dur=max(2.0, o["road_s"])) for s in EVENT_ROADS.values()]
    specs += events
    # the events' time responses are figures: their traces are kept
    items = [(s, loop, pi_gains, s in events) for s in specs for loop in ALL_LOOPS]
    res = ev.map(jobs.drive, pset, items, f"[{pset}] roads and speeds ({len(specs)} roads x {len(ALL_LOOPS)} loops)")
    out: dict[str, dict[str, Any]] = {}
    event_traces: dict[str, dict[str, Any]] = {}
    for (s, loop, _, keep), (m, tr) in zip(items, res):
        out.setdefault(s, {})[loop] = m
        if keep:
            event_traces.setdefault(s, {})[loop] = tr
    return out, event_traces


def evaluate_set(ev: Evaluation, pset: str, robust_info: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Everything of one parameter set but the boundary: PI tuning first (the other loops' drives
    need its gains), then the nominal drives, the sweep and the roads side by side."""
    p, cfg = jobs.ctx(pset)
    r: dict[str, Any] = dict(controller={k: cfg[k] for k in design.CONFIG_KEYS}, design=cfg["design"],
             robust_variant=robust_info)
    r["pi_tuning"] = pi_tuning(ev, pset)
    pi_gains = (r["pi_tuning"]["kp_V_per_N"], r["pi_tuning"]["ki_V_per_Ns"])
    (r["nominal"], traces), r["sweep"], (r["roads"], events) = ev.runner.concurrently(
        lambda: nominal(ev, pset, pi_gains), lambda: sweep(ev, pset, pi_gains), lambda: roads(ev, pset, pi_gains))
    r["limits"] = limits.limits(p.actuator, r["nominal"], traces, r["sweep"])
    return r, dict(nominal=traces, events=events)


# ------------------------------------------------------------------------------------ targets
def _le2x(p95: float | None, nominal: float | None) -> bool:
    return bool(p95 is not None and nominal is not None and math.isfinite(p95) and p95 <= 2.0 * nominal)


def targets(results: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    t: dict[str, dict[str, Any]] = {}
    for pset, r in results["sets"].items():
        st = r["sweep"]["stats"]
        ol, pi = st["open_loop"], st["pi"]
        tdc = st["tdc"]
        d: dict[str, Any] = {}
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
def build_libraries(sets: Iterable[str]) -> tuple[dict[str, bytes], dict[str, dict[str, Any]]]:
    """Build every core library the jobs load (one per set and variant) here, before any worker
    starts: (variant -> library bytes, set -> robust variant info)."""
    libs: dict[str, bytes] = {}
    robust_info: dict[str, dict[str, Any]] = {}
    for pset in sets:
        name, _, robust_info[pset] = variants.robust(pset)
        for v in (pset, name, variants.bare(pset), variants.force_loop(pset)):
            libs[v] = fxcore.build(v).read_bytes()
    return libs, robust_info


def _parser() -> argparse.ArgumentParser:
    ap = console.ArgumentParser(prog="plant-sim report", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="build/report")
    ap.add_argument("--form", default="full", help=f"one of {', '.join(FORMS)} (default full)")
    ap.add_argument("--ci", action="store_true", help="the same as --form ci (short form, CI)")
    ap.add_argument("--sets", help="comma-separated parameter sets (default: seed,low_leak)")
    ap.add_argument("--cases", type=int, help="Monte Carlo box samples per set (the form's number otherwise)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--serial", action="store_true", help="every job in this process, no Dask")
    where.add_argument("--workers", type=int, help="LocalCluster worker processes (default: every core)")
    where.add_argument("--scheduler", help=f"a running Dask scheduler, tcp://host:8786 (or ${cluster.SCHEDULER_ENV})")
    ap.add_argument("--store", help="finished jobs, one file each (default OUT/store); a run resumes from it")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--rerender", action="store_true",
                    help="recompute statistics, targets and report.md from OUT/results.json (no drives)")
    ap.add_argument("--doc", action="append", default=[],
                    help="with --rerender: also rewrite the generated blocks of this Markdown file "
                         "(docs/evaluation.md, README.md; repeatable)")
    return ap


def options(a: argparse.Namespace) -> dict[str, Any]:
    form = "ci" if a.ci else a.form
    if form not in FORMS:
        raise EvaluationError(f"--form {form!r}: not a form; the forms are {', '.join(FORMS)}")
    opts = dict(FORMS[form], form=form)
    if a.sets:
        opts["sets"] = tuple(s for s in a.sets.split(",") if s)
    if a.cases is not None:
        if a.cases < 1:
            raise EvaluationError(f"--cases {a.cases}: must be >= 1")
        opts["cases"] = a.cases
    if a.workers is not None and a.workers < 1:
        raise EvaluationError(f"--workers {a.workers}: must be >= 1")
    return opts


def main(argv: Sequence[str] | None = None) -> int:
    ap = _parser()
    a = ap.parse_args(argv)
    if a.rerender:
        try:
            return rerender(Path(a.out), a.doc)
        except (report.DocError, OSError) as e:
            print(f"{ap.prog}: error: {e}", file=sys.stderr)
            return 2
    try:
        opts = options(a)
    except EvaluationError as e:
        ap.error(str(e))
    form = opts.pop("form")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        store = S.Store(Path(a.store) if a.store else out / "store")
    except S.StoreError as e:
        return console.fail("plant-sim report", e)
    t0 = time.perf_counter()
    libs, robust_info = build_libraries(opts["sets"])
    code = S.code_hash()
    salts = {ps: code + S.set_hash(ps, libs) for ps in opts["sets"]}
    runner = cluster.open_runner(store, libs, serial=a.serial, workers=a.workers, scheduler=a.scheduler,
                                 quiet=a.quiet)
    try:
        n_sweep = opts["cases"] * len(sweep_roads(opts))
        log(f"evaluation ({form} form): sets {', '.join(opts['sets'])}, {n_sweep} sweep cases each; "
            f"{runner.describe()}; store {store.root} ({len(store)} jobs) -> {out}", a.quiet)
        ev = Evaluation(opts, runner, salts, a.quiet)
        results: dict[str, Any] = dict(git=_git_state(), form=form, options={k: (list(v) if isinstance(v, tuple) else v)
                                                             for k, v in opts.items()}, sets={})
        sets = list(opts["sets"])
        done = runner.concurrently(*[lambda ps=ps: evaluate_set(ev, ps, robust_info[ps]) for ps in sets],
                                   *[lambda ps=ps: boundary(ev, ps) for ps in sets])
        traces = {}
        for ps, (r, tr), b in zip(sets, done[:len(sets)], done[len(sets):]):
            r["boundary"] = b
            results["sets"][ps] = r
            traces[ps] = tr
        results["execution"] = dict(runner=runner.describe(), store=str(store.root), jobs_loaded=runner.loaded,
                                    jobs_computed=runner.computed, jobs_by_set=runner.counts)
    finally:
        runner.close()
    results["targets"] = targets(results)
    figs = []
    if not a.no_figures:
        log("figures", a.quiet)
        figs = report.figures(out, results, traces)
    results["figures"] = [f.name for f in figs]
    results["runtime_s"] = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps(results, indent=1, default=_json_default) + "\n")
    (out / "report.md").write_text(report.markdown(results))
    log(f"report: {out / 'report.md'}  results: {out / 'results.json'}  ({results['runtime_s']:.0f} s; "
        f"jobs: {runner.computed} computed, {runner.loaded} from the store)", a.quiet)
    print(report.summary(results))
    return 0


def _git_state() -> dict[str, Any]:
    """HEAD and the uncommitted files the evaluation depends on (so a report says what it ran)."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, timeout=10).stdout.strip()
        st = subprocess.run(["git", "status", "--porcelain", "--", "firmware/core", "plant_sim", "dbc"],
                            cwd=ROOT, capture_output=True, text=True, timeout=10).stdout.splitlines()
    except (OSError, subprocess.SubprocessError):
        return dict(head=None, modified=None)
    return dict(head=head, modified=[ln[3:] for ln in st if not ln[3:].startswith("plant_sim/evaluation")])


def rerender(out: Path, docs: Iterable[str | Path] = ()) -> int:
    results = json.loads((out / "results.json").read_text())
    for r in results["sets"].values():
        r["sweep"]["stats"] = stats.sweep_stats(r["sweep"]["nominal"], r["sweep"]["cases"])
    results["targets"] = targets(results)
    (out / "results.json").write_text(json.dumps(results, indent=1, default=_json_default) + "\n")
    (out / "report.md").write_text(report.markdown(results))
    for doc in docs:
        report.write_doc(results, doc)
    print(report.summary(results))
    return 0


def _json_default(o: object) -> int | float | bool | list[Any]:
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
