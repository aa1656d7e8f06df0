"""Figures and the Markdown report of the evaluation (plant_sim.evaluation.run)."""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import signal

from plant_sim.sim import metrics, scorecard
from plant_sim.sim import plots, response
from plant_sim.physics.params import load_params
from plant_sim.physics.roads import event_start, from_spec
from . import loops as L
from .stats import bare_unstable, road_group

if TYPE_CHECKING:
    from matplotlib.figure import Figure

COLORS = {"passive": "k", "lqr_ideal": "C0", "tdc": "C2", "tdc_loop": "C2", "open_loop": "C3", "pi": "C1",
          "tdc_robust": "C4", "tdc_oracle": "C5"}
LABELS = {"passive": "passive", "lqr_ideal": "LQR, ideal force", "tdc": "shipped: LQR + TDC + scheduler (core)",
          "tdc_loop": "TDC force loop, scheduler off (core)",
          "open_loop": "open loop / TDC OFF (core)", "pi": "PI + feed-forward",
          "tdc_robust": "TDC, B_hat for the whole box (core)",
          "tdc_oracle": "TDC, B_hat matched to each case's plant (oracle, float)"}
SUBSETS = {"all": "TDC (nominal design), whole box",
           "no_extra_delay": "TDC (nominal design), whole box, no extra delay",
           "inside_declared_range": "TDC (nominal design), cases inside its declared range",
           "inside_declared_range_no_extra_delay": "TDC (nominal design), inside its declared range, no extra delay",
           "robust_all": "TDC with B_hat sized for the whole box, whole box",
           "oracle_no_extra_delay": "TDC with B_hat matched to each case's plant (oracle), no extra delay"}


def _sweep_loops(sw: Mapping[str, Any]) -> list[str]:
    return [lp for lp in L.LOOPS + (L.ROBUST, L.ORACLE) if lp in sw["stats"]]


def _set_columns(sets: Sequence[str], rows: int = 1, height: float = 4.5, **kw: Any) -> tuple[Figure, np.ndarray]:
    """(fig, ax[rows, len(sets)]): one column of panels per parameter set, as every figure here."""
    return plots.pyplot().subplots(rows, len(sets), figsize=(6.5 * len(sets), height), squeeze=False,
                                   **kw)


def _fmt(v: float | bool | None, spec: str = ".1f", none: str = "-") -> str:
    if v is None:
        return none
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float) and not math.isfinite(v):
        return "inf"
    return format(v, spec)


# ------------------------------------------------------------------------------------ figures
def figures(out: str | Path, results: Mapping[str, Any], drives: Mapping[str, Mapping[str, Any]]) -> list[Path]:
    """drives: per set, {"nominal": {loop: trace}, "events": {road spec: {loop: trace}}}."""
    out_dir = Path(out)
    files = []
    sets = list(results["sets"])
    traces = {ps: drives[ps]["nominal"] for ps in sets}
    files.append(_fig_frequency(out_dir, results, traces, sets))
    files.append(_fig_tracking(out_dir, results, traces, sets))
    files.append(_fig_traces(out_dir, results, traces, sets))
    files.append(_fig_sweep(out_dir, results, sets))
    files.append(_fig_stability(out_dir, results, sets))
    files.append(_fig_roads(out_dir, results, sets))
    files.append(_fig_events(out_dir, {ps: drives[ps]["events"] for ps in sets}, sets))
    return files


def _fig_frequency(out: Path, results: Mapping[str, Any], traces: Mapping[str, Mapping[str, Any]], sets: Sequence[str]) -> Path:
    """Per set: the analytic curves of the linear model (sim.response) and the drives' H1
    estimates, in dB on one scale per row, so that the sets compare at a glance."""
    fig, ax = _set_columns(sets, rows=2, height=8, sharey="row")
    f = np.logspace(-1, math.log10(50), 300)
    db = response.db
    for j, pset in enumerate(sets):
        p = load_params(pset)
        for curve, hs in response.linear_responses(p, results["sets"][pset]["controller"], f).items():
            ls = ":" if curve == "closed_loop" else "-"
            color = COLORS["tdc" if curve == "closed_loop" else curve]
            for a, h in zip(ax[:, j], hs):
                a.semilogx(f, db(h), ls, color=color, lw=2, label=response.LABELS[curve])
        road = from_spec(results["sets"][pset]["nominal"]["road"])
        zr = road.zr - np.mean(road.zr)
        nper = min(2048, len(zr) // 4)
        for loop in ("passive", "tdc", "open_loop", "pi"):
            res = traces[pset].get(loop)
            if res is None:
                continue
            fw, pxx = signal.welch(zr, 1 / road.dt, nperseg=nper)
            _, pxa = signal.csd(zr, res["accel"], 1 / road.dt, nperseg=nper)
            _, pxt = signal.csd(zr, res["x"][1:, 2], 1 / road.dt, nperseg=nper)
            sel = (fw > 0.5) & (fw <= 45)
            dash = "--" if loop != "passive" else (0, (1, 3))    # a drive; the passive one dotted
            for a, pxy in zip(ax[:, j], (pxa, pxt)):
                a.semilogx(fw[sel], db(pxy[sel] / pxx[sel]), linestyle=dash, color=COLORS[loop], lw=1,
                           label=f"{LABELS[loop]} (drive, H1)")
        ax[0, j].set_title(f"sprung acceleration / road height  [{pset}]")
        ax[1, j].set_title(f"tyre deflection / road height  [{pset}]\n(the drive's tyre lifts off "
                           f"the road, the linear model's never does)", fontsize=9)
        ax[0, j].set_ylabel("|zs''/zr| (dB re 1 1/s^2)")
        ax[1, j].set_ylabel("|(zu-zr)/zr| (dB)")
        ax[1, j].set_xlabel("frequency (Hz)")
        for a in ax[:, j]:
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=6)
    return plots.save_figure(fig, out / "frequency_response.png")


def _window(res: Mapping[str, Any], t0: float, t1: float) -> np.ndarray:
    t = res["t"][:-1]
    return (t >= t0) & (t < t1)


def _force_loops(runs: Mapping[str, Any]) -> tuple[str, ...]:
    """The loops of the force-tracking figures: TDC as the force loop alone (scheduler off) where
    the drive has it, the shipped controller otherwise (older results)."""
    return ((L.FORCE_LOOP if L.FORCE_LOOP in runs else "tdc"), "open_loop", "pi")


def _fig_tracking(out: Path, results: Mapping[str, Any], traces: Mapping[str, Mapping[str, Any]], sets: Sequence[str]) -> Path:
    lps = _force_loops(traces[sets[0]])
    fig, ax = _set_columns(sets, rows=len(lps), height=8, sharex=True)
    for j, pset in enumerate(sets):
        p = load_params(pset)
        for i, loop in enumerate(lps):
            res = traces[pset][loop]
            dur = res["t"][-1]
            t0 = min(1.0, 0.3 * dur)
            t1 = t0 + min(0.5, 0.4 * dur)
            sel = _window(res, t0, t1)
            n = len(res["r"])
            rc = metrics.clipped_reference(p.actuator, res["r"], res["F"], res["x"][:, 1] - res["x"][:, 3],
                                           res["dt"])
            t = res["t"][:n] + res["dt"]
            a = ax[i, j]
            a.plot(t[sel], res["r"][sel], "C0-", lw=0.9, label="LQR reference r(k), drawn at k+1")
            a.plot(t[sel], rc[sel], "C1:", lw=1.1, label="r clipped to the reachable band")
            a.plot(t[sel], res["F"][1:n + 1][sel], color=COLORS[loop], lw=1.0, label="actuator force F(k+1)")
            m = results["sets"][pset]["nominal"]["runs"][loop]
            a.set_title(f"[{pset}] {LABELS[loop]}: err where reachable {_fmt(m.get(L.TRACK_KEY), '.0f')} N, "
                        f"unreachable {_fmt(_pc(m.get('reference_unreachable_share')), '.0f')} %, "
                        f"unclipped {_fmt(m.get('rms_force_error_unclipped'), '.0f')} N", fontsize=9)
            a.set_ylabel("force (N)")
            a.grid(alpha=0.3)
            a.legend(fontsize=6, loc="upper right")
        ax[-1, j].set_xlabel("t (s)")
    return plots.save_figure(fig, out / "force_tracking.png")


def _fig_traces(out: Path, results: Mapping[str, Any], traces: Mapping[str, Mapping[str, Any]], sets: Sequence[str]) -> Path:
    fig, ax = _set_columns(sets, rows=2, height=6.5, sharex=True)
    for j, pset in enumerate(sets):
        for loop in ("passive", "open_loop", "tdc"):
            res = traces[pset][loop]
            dur = res["t"][-1]
            t0, t1 = min(1.0, 0.2 * dur), min(3.0, 0.8 * dur)
            t = res["t"][1:]
            sel = (t >= t0) & (t < t1)
            lab = {"open_loop": "TDC OFF (open loop)", "tdc": "TDC ON", "passive": "passive"}[loop]
            ax[0, j].plot(t[sel], res["accel"][sel], color=COLORS[loop], lw=0.8, label=lab)
            ax[1, j].plot(t[sel], 1e3 * res["x"][1:, 2][sel], color=COLORS[loop], lw=0.8, label=lab)
        ax[0, j].set_title(f"[{pset}] sprung acceleration, {results['sets'][pset]['nominal']['road']}")
        ax[1, j].set_title(f"[{pset}] tyre deflection")
        ax[0, j].set_ylabel("m/s^2")
        ax[1, j].set_ylabel("mm")
        ax[1, j].set_xlabel("t (s)")
        for a in ax[:, j]:
            a.grid(alpha=0.3)
            a.legend(fontsize=7, loc="upper right")
    return plots.save_figure(fig, out / "time_traces_tdc_on_off.png")


EVENT_LOOPS = ("passive", "lqr_ideal", "tdc")


def _fig_events(out: Path, events: Mapping[str, Mapping[str, Mapping[str, Any]]], sets: Sequence[str]) -> Path:
    """Bump and pothole: sprung acceleration and tyre deflection against time, one column per set,
    one shared scale per row (the same event reads the same on every set)."""
    specs = list(events[sets[0]])
    rows = [(spec, sig) for spec in specs for sig in ("accel", "tyre")]
    starts = {spec: event_start(from_spec(spec)) or 0.0 for spec in specs}    # one road build each
    fig, ax = _set_columns(sets, rows=len(rows), height=2.6 * len(rows), sharex=True, sharey="row")
    for j, pset in enumerate(sets):
        for i, (spec, sig) in enumerate(rows):
            start = starts[spec]
            a = ax[i, j]
            for loop in EVENT_LOOPS:
                res = events[pset][spec].get(loop)
                if res is None:
                    continue
                t = res["t"][1:] - start
                sel = (t >= plots.EVENT_WINDOW_S[0]) & (t < plots.EVENT_WINDOW_S[1])
                y = res["accel"] if sig == "accel" else 1e3 * res["x"][1:, 2]
                a.plot(t[sel], y[sel], color=COLORS[loop], lw=1.0, label=LABELS[loop])
            a.set_title(f"[{pset}] {spec}: " + ("sprung acceleration" if sig == "accel" else "tyre deflection"),
                        fontsize=9)
            a.set_ylabel("m/s^2" if sig == "accel" else "mm")
            a.grid(alpha=0.3)
            a.legend(fontsize=6, loc="upper right")
        ax[-1, j].set_xlabel("t from the event's start (s)")
    return plots.save_figure(fig, out / "event_responses.png")


def _fig_sweep(out: Path, results: Mapping[str, Any], sets: Sequence[str]) -> Path:
    fig, ax = _set_columns(sets, sharey=True)
    for a, pset in zip(ax[0], sets):
        sw = results["sets"][pset]["sweep"]
        data, labels = [], []
        lps = _sweep_loops(sw)
        for loop in lps:
            e = [c["loops"][loop].get(L.TRACK_KEY) for c in sw["cases"]]
            e = [x if x is not None else np.nan for x in e]
            data.append(e)
            nu = sum(bool(c["loops"][loop].get("unstable")) for c in sw["cases"])
            labels.append(f"{loop}\n({nu} unstable)")
        a.boxplot([np.asarray(d)[np.isfinite(d)] for d in data], labels=labels, whis=(5, 95))
        for i, loop in enumerate(lps):
            a.plot([i + 1], [sw["nominal"]["loops"][loop].get(L.TRACK_KEY)], "r*", ms=10,
                   label="nominal" if i == 0 else None)
            st = sw["stats"][loop]["all"]
            if st["p95"] is not None and math.isfinite(st["p95"]):
                a.plot([i + 1], [st["p95"]], "bv", label="p95" if i == 0 else None)
        a.set_yscale("log")
        a.set_ylabel("RMS force error where reachable (N)")
        a.set_title(f"[{pset}] uncertainty sweep, {len(sw['cases'])} cases (whiskers p5-p95)")
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7)
    return plots.save_figure(fig, out / "sweep_tracking_error.png")


def _fig_stability(out: Path, results: Mapping[str, Any], sets: Sequence[str]) -> Path:
    fig, ax = _set_columns(sets, sharex=True, sharey=True)
    for a, pset in zip(ax[0], sets):
        sw = results["sets"][pset]["sweep"]
        b = results["sets"][pset]["boundary"]
        for d, mk in ((0, "o"), (1, "s")):
            cs = [c for c in sw["cases"] if c["case"]["extra_delay"] == d]
            x = [c["predict"]["spectral_radius"] for c in cs]
            y = [c["loops"]["tdc"].get(L.TRACK_KEY) or np.nan for c in cs]
            col = ["C3" if bare_unstable(c) else "C2" for c in cs]
            a.scatter(x, y, c=col, marker=mk, s=14,
                      label=f"extra delay {d} (red: the bare law unstable in the probe)")
        a.axvline(1.0, color="k", ls="--", lw=1, label="predicted bound |z|max = 1")
        a.set_yscale("log")
        a.set_xlabel("predicted spectral radius of the TDC error recursion (true plant, nominal controller)")
        a.set_ylabel("TDC RMS force error where reachable (N)")
        bf = b.get("flow_gain_factor_d0", {})
        a.set_title(f"[{pset}] boundary in plant gain: formula x{_fmt(bf.get('formula'), '.3f')}, "
                    f"measured x{_fmt(bf.get('measured'), '.3f')}", fontsize=9)
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=6)
    return plots.save_figure(fig, out / "tdc_stability.png")


def _fig_roads(out: Path, results: Mapping[str, Any], sets: Sequence[str]) -> Path:
    """Comfort against the passive car (bars from 0 on a linear axis, one scale for every set):
    below the zero line rides better than passive."""
    fig, ax = _set_columns(sets, sharey=True)
    loops = ("lqr_ideal", "tdc", "open_loop", "pi")
    for a, pset in zip(ax[0], sets):
        rd = results["sets"][pset]["roads"]
        iso = [s for s in rd if s.startswith("iso8608")]
        xs = np.arange(len(iso))
        w = 0.8 / len(loops)
        for i, loop in enumerate(loops):
            v = [100.0 * (rd[s][loop]["rms_wk_accel"] / rd[s]["passive"]["rms_wk_accel"] - 1.0)
                 if rd[s][loop]["rms_wk_accel"] and rd[s]["passive"]["rms_wk_accel"] else np.nan for s in iso]
            a.bar(xs + (i - (len(loops) - 1) / 2) * w, v, w, color=COLORS[loop], label=LABELS[loop])
        a.axhline(0.0, color=COLORS["passive"], lw=1.2, label=LABELS["passive"])
        a.set_xticks(xs)
        a.set_xticklabels([":".join(s.split(":")[1:3]) for s in iso], rotation=60, fontsize=7)
        a.set_ylabel("ISO 2631-1 Wk-weighted RMS accel a_w vs passive (%)")
        a.set_title(f"[{pset}] comfort vs passive by ISO 8608 class : speed (m/s)")
        a.grid(alpha=0.3, axis="y")
        a.legend(fontsize=6)
    return plots.save_figure(fig, out / "roads_comfort.png")


# ------------------------------------------------------------------------------------ text
def summary(results: Mapping[str, Any]) -> str:
    lines = [f"evaluation ({results['form']} form), {results['runtime_s']:.0f} s"]
    for pset, r in results["sets"].items():
        lines.append(f"  RIDE [{pset}] shipped controller (TDC) vs passive: {ride_outcome_text(pset, r)}")
    for pset, t in results["targets"].items():
        for subset in (s for s in SUBSETS if s in t):
            d = t[subset]
            lines.append(
                f"  [{pset}/{subset}, n={d['n']}] TDC p95 (error where reachable) {_fmt(d['tdc_p95'])} N (nominal "
                f"{_fmt(d['tdc_nominal'])}, x{_fmt(_ratio(d['tdc_p95'], d['tdc_nominal']), '.2f')}); "
                f"open loop p95 {_fmt(d['open_loop_p95'])}; PI p95 {_fmt(d['pi_p95'])}; "
                f"<=2x nominal {_fmt(d['p95_le_2x_nominal'])}, <=OL/2 {_fmt(d['p95_le_half_open_loop'])}, "
                f"<PI {_fmt(d['p95_lt_pi'])}; TDC unstable / went passive {_up(d)}")
        lines.append(f"  [{pset}] no TDC instability inside the declared range: "
                     f"{_fmt(t['no_instability_inside_declared_range'])} (without extra delay: "
                     f"{_fmt(t.get('no_instability_inside_declared_range_no_extra_delay'))}); no fail-safe inside it: "
                     f"{_fmt(t.get('no_failsafe_inside_declared_range'))}; every instability "
                     f"predicted: {_fmt(t.get('every_instability_predicted'))}; boundary vs formula "
                     f"{_fmt(100 * t['boundary_rel_diff'] if t['boundary_rel_diff'] is not None else None, '+.1f')} % "
                     f"(within {100 * t.get('boundary_tolerance', 0.05):.0f} %: {_fmt(t['boundary_matches_formula'])}); "
                     f"{_monitor_roads(t)}")
    return "\n".join(lines)


def _monitor_roads(t: Mapping[str, Any]) -> str:
    """The oscillation monitor on the nominal plant's road drives (it must not trip there)."""
    tripped = t.get("monitor_tripped_on_roads")
    if tripped is None:
        return "oscillation monitor on the nominal plant's roads: -"
    return (f"oscillation monitor tripped on {len(tripped)} of the nominal plant's {t['monitor_road_drives']} "
            f"road drives" + (f" ({', '.join(tripped)})" if tripped else ""))


def _up(d: Mapping[str, Any]) -> str:
    """'unstable / went passive' cases of a target subset (the monitor's OSC_PERSISTS fail-safe)."""
    return f"{d['tdc_unstable_cases']} / {_fmt(d.get('tdc_passive_cases'), 'd')}"


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or not math.isfinite(a) or b == 0:
        return None
    return a / b


def markdown(results: Mapping[str, Any]) -> str:
    o = results["options"]
    md = [f"# Evaluation report ({results['form']} form)", "",
          f"Generated by `make {'report-ci' if results['form'] == 'ci' else 'report'}` "
          f"(`python -m plant_sim.evaluation`) in {results['runtime_s']:.0f} s. Definitions and method: "
          "docs/evaluation.md. All force loops get the same LQR reference of the nominal design; TDC "
          "and open loop are the fixed-point firmware core (plant_sim.control.fxcore), PI is plant_sim.control.pi_loop.",
          "", f"Options: {o}", "",
          f"Code: git {results.get('git', {}).get('head')}; uncommitted files it used: "
          f"{results.get('git', {}).get('modified') or 'none'}", ""]
    md += ["## Targets", "",
           "| set | cases | TDC nominal N | TDC p95 N | p95/nominal | OL p95 N | PI p95 N | p95 <= 2x nom | "
           "p95 <= OL/2 | p95 < PI | TDC unstable / went passive |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for pset, t in results["targets"].items():
        for subset in (s for s in SUBSETS if s in t):
            d = t[subset]
            md.append(f"| {pset}: {SUBSETS[subset]} | {d['n']} | {_fmt(d['tdc_nominal'])} | "
                      f"{_fmt(d['tdc_p95'])} | {_fmt(_ratio(d['tdc_p95'], d['tdc_nominal']), '.2f')} | "
                      f"{_fmt(d['open_loop_p95'])} | {_fmt(d['pi_p95'])} | {_fmt(d['p95_le_2x_nominal'])} | "
                      f"{_fmt(d['p95_le_half_open_loop'])} | {_fmt(d['p95_lt_pi'])} | {_up(d)} |")
    md.append("")
    for pset, t in results["targets"].items():
        md.append(f"- **{pset}**: no TDC instability inside the declared range: "
                  f"{_fmt(t['no_instability_inside_declared_range'])} (without extra delay, the written "
                  f"condition's scope: {_fmt(t.get('no_instability_inside_declared_range_no_extra_delay'))}); "
                  f"no fail-safe (OSC_PERSISTS) inside it: {_fmt(t.get('no_failsafe_inside_declared_range'))}; "
                  f"every instability predicted by the root test: {_fmt(t.get('every_instability_predicted'))}; "
                  f"measured boundary vs formula: "
                  f"{_fmt(100 * t['boundary_rel_diff'] if t['boundary_rel_diff'] is not None else None, '+.1f')} % "
                  f"(within {100 * t.get('boundary_tolerance', 0.05):.0f} %: {_fmt(t['boundary_matches_formula'])}); "
                  f"formula on the safe side: {_fmt(t.get('formula_on_safe_side'))}"
                  + (f" (not at {', '.join(t['formula_not_safe_at'])})" if t.get("formula_not_safe_at") else "")
                  + f"; {_monitor_roads(t)}.")
    md.append("")
    for pset, r in results["sets"].items():
        md += _set_section(pset, r)
    md += ["## Figures", ""] + [f"![{f}]({f})" for f in results.get("figures", [])] + [""]
    return "\n".join(md)


def _set_section(pset: str, r: Mapping[str, Any]) -> list[str]:
    md = [f"## Parameter set `{pset}`", ""]
    d = r["design"]
    md.append(f"Controller (nominal, compiled into the core): g = 1/(B_hat T) = "
              f"{r['controller']['tdc_gain_V_per_N']:.5g} V/N, declared gamma_max = "
              f"{r['controller']['gamma_max_N_per_V']:.4g} N/V, nominal kappa (design model) = "
              f"{d['kappa_nom']:.3f}, F_lim = {r['controller']['force_limit_N']:.0f} N.")
    rv = r.get("robust_variant")
    if rv:
        md += ["", f"Robust variant `{rv['variant']}` (same procedure, B_hat x{rv['b_hat_factor']:.2f} so that "
                   f"the condition covers the box corner {rv['box_corner']}, gamma_eff there "
                   f"{rv['box_gamma_eff_N_per_V']:.4g} N/V): g = {rv['g_V_per_N']:.4g} V/N, kappa on the "
                   f"nominal plant {rv['nominal_kappa_true_plant']:.3f}."]
    pt = r["pi_tuning"]
    md += ["", f"PI tuning (nominal plant, {pt['road']}): Kp = {pt['kp_V_per_N']:.4g} V/N, "
               f"Ki = {pt['ki_V_per_Ns']:.4g} V/(N s) (loop gains kp = {pt['kp_loop']:.3f}, "
               f"ki = {pt['ki_loop']:.3f}); GM {pt['gm_db']:.1f} dB, PM {pt['pm_deg']:.0f} deg; "
               f"{pt['candidates']} candidates; method: {pt['method']}.", ""]
    md += [f"### Nominal drive ({r['nominal']['road']})", ""] + ride_table(pset, r["nominal"]["runs"], r["nominal"]["road"])
    sw = r["sweep"]
    road = sw["road"] if isinstance(sw["road"], str) else (
        f"{len(sw['road'])} roads, ISO 8608 class:speed {', '.join(road_group(r) for r in sw['road'])}, "
        f"{sw['road'][0].split(':')[3]} s, seed {sw['road'][0].split(':')[4]}")
    md += ["", f"### Uncertainty sweep ({len(sw['cases'])} cases, {road})", "",
           "| loop | subset | n | nominal N | p5 | p50 | p95 N | p95/nominal | unstable | accel p50/p95 | "
           "tyre mm p50/p95 | sat % p50/p95 |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for loop in _sweep_loops(sw):
        for subset in ("all", "no_extra_delay", "inside_declared_range", "inside_declared_range_no_extra_delay",
                       "inside_declared_range_extra_delay", "predicted_stable"):
            if subset not in sw["stats"][loop]:
                continue
            s = sw["stats"][loop][subset]
            md.append(f"| {loop} | {subset.replace('_', ' ')} | {s['n']} | {_fmt(s['nominal'])} | {_fmt(s['p5'])} | "
                      f"{_fmt(s['p50'])} | {_fmt(s['p95'])} | {_fmt(s['p95_over_nominal'], '.2f')} | {s['unstable']} | "
                      f"{_fmt(s['rms_sprung_accel_p50'], '.2f')}/{_fmt(s['rms_sprung_accel_p95'], '.2f')} | "
                      f"{_fmt(_mm(s['rms_tire_deflection_p50']), '.2f')}/{_fmt(_mm(s['rms_tire_deflection_p95']), '.2f')} | "
                      f"{_fmt(_pc(s['saturation_share_p50']), '.0f')}/{_fmt(_pc(s['saturation_share_p95']), '.0f')} |")
    md += ["", "Percentiles of the error where reachable (N) with their 95 % confidence intervals (order "
               "statistics; '-' where the sample is too small to close one), unstable share with its 95 % "
               "Wilson interval (plant_sim.evaluation.stats):", ""] + CI_HEAD
    md += [_ci_row(loop, subset.replace("_", " "), sw["stats"][loop][subset]) for loop in _sweep_loops(sw)
           for subset in ("all", "inside_declared_range_no_extra_delay") if subset in sw["stats"][loop]]
    if "by_road" in sw["stats"]:
        md += ["", "By road (ISO 8608 class : speed m/s), whole box:", ""] + CI_HEAD
        md += [_ci_row(loop, grp, s) for loop, groups in sw["stats"]["by_road"].items() for grp, s in groups.items()]
    c = sw["stats"]["tdc_prediction_vs_probe"]
    md += ["", f"TDC: predicted unstable share of the box {_fmt(_pc(sw['stats']['tdc_predicted_unstable_share']), '.0f')} %; "
               f"prediction vs probe: {c['tp']} unstable/unstable, {c['tn']} stable/stable, "
               f"{c['fp']} probe-unstable but predicted stable, {c['fn']} predicted unstable but probe-stable.",
               "", f"TDC instabilities inside the declared range by extra delay (0 / 1 sample): "
                   f"{sw['stats'].get('inside_declared_range_unstable_by_delay')}; of them with the written "
                   f"(no-extra-delay) condition satisfied: "
                   f"{sw['stats'].get('inside_declared_range_unstable_written_condition_holds')} (the prediction "
                   "is the delay-extended root test).", "",
               f"Oscillation monitor (TDC, ECU_Status DETUNED): tripped in {sw['stats']['tdc']['all'].get('detuned', '-')} "
               f"of {sw['stats']['tdc']['all']['n']} cases ({sw['stats']['tdc']['no_extra_delay'].get('detuned', '-')} "
               f"of {sw['stats']['tdc']['no_extra_delay']['n']} without extra delay); it could not stop the "
               f"oscillation and the ECU went passive (OSC_PERSISTS) in {sw['stats']['tdc']['all'].get('passive', '-')}.", ""]
    if "limits" in r:
        md += [f"### What any loop is up against (nominal drive {r['limits']['road']}; sweep gains)", ""]
        md += LIMITS_HEAD + [_limits_row(pset, r["limits"]), ""]
    b = r["boundary"]
    md += ["### Instability boundary of the TDC loop", "",
           f"Written condition (docs/control-law.md, phi_hat = {b.get('phi_hat', 1.0):.3g}): "
           f"gamma_eff g (2 phi_hat + T/tau_e) < 2, i.e. "
           f"gamma_eff < {b['gamma_eff_critical_N_per_V']:.4g} N/V with the compiled g; the design declares "
           f"gamma_max = {b['declared_gamma_max_N_per_V']:.4g} N/V.", "",
           "| swept plant parameter | extra delay | formula factor | measured factor (core) | diff | "
           "kappa at formula | kappa_crit theory |", "|---|---|---|---|---|---|---|"]
    for k, v in b.items():
        if not isinstance(v, dict):
            continue
        md.append(f"| {v.get('parameter', k)} | {v.get('delay', '-')} | {_fmt(v.get('formula'), '.4g')} | "
                  f"{_fmt(v.get('measured'), '.4g')} | {_fmt(_pc(v.get('rel_diff')), '+.1f')} % | "
                  f"{_fmt(v.get('kappa_critical'), '.3f')} | {_fmt(v.get('kappa_critical_theory'), '.3f')} |"
                  + (f" {v['note']}" if v.get("note") else "")
                  + (f" nominal plant: {v['nominal_plant']}" if v.get("nominal_plant", "stable") != "stable" else ""))
    md += ["", "### Roads and speeds (nominal plant)", "",
           "| road | loop | verdict | RMS accel (vs passive) | a_w (Wk) | RMS tyre mm (vs passive) | max accel | "
           "max tyre mm | max travel mm | F err where reachable N | unreachable % | unclipped N | sat % |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s, runs in r["roads"].items():
        card = scorecard.scorecard(pset, runs, road=s)
        for loop, m in runs.items():
            c = card["runs"][loop]
            md.append(f"| {s} | {loop} | {_verdict(c)} | {_fmt(m['rms_sprung_accel'], '.3f')} "
                      f"({_chg(c, 'rms_sprung_accel')}) | {_fmt(m['rms_wk_accel'], '.3f')} | "
                      f"{_fmt(_mm(m['rms_tire_deflection']), '.3f')} ({_chg(c, 'rms_tire_deflection')}) | "
                      f"{_fmt(m['max_abs_accel'], '.2f')} | "
                      f"{_fmt(_mm(m['max_abs_tire_deflection']), '.2f')} | {_fmt(_mm(m['max_abs_susp_travel']), '.1f')} | "
                      f"{_fmt(m.get(L.TRACK_KEY))} | {_fmt(_pc(m.get('reference_unreachable_share')), '.0f')} | "
                      f"{_fmt(m.get('rms_force_error_unclipped'))} | {_fmt(_pc(m.get('saturation_share')), '.0f')} |")
    md.append("")
    return md


CI_HEAD = ["| loop | cases | n | p50 N [95 % CI] | p95 N [95 % CI] | p99 N [95 % CI] | unstable share [95 % CI] |",
           "|---|---|---|---|---|---|---|"]


def _ci(v: Sequence[float | None], spec: str = ".1f") -> str:
    return f"[{_fmt(v[0], spec)}, {_fmt(v[1], spec)}]"


def _ci_row(loop: str, label: str, s: Mapping[str, Any]) -> str:
    """One row of the confidence table: percentiles and the unstable share with their intervals."""
    q = " | ".join(f"{_fmt(s[f'p{k}'])} {_ci(s[f'p{k}_ci95'])}" for k in (50, 95, 99))
    sh = s["unstable_share_ci95"]
    return (f"| {loop} | {label} | {s['n']} | {q} | {_fmt(_pc(s['unstable_share']), '.1f')} % "
            f"[{_fmt(_pc(sh[0]), '.1f')}, {_fmt(_pc(sh[1]), '.1f')}] % |")


def _mm(v: float | None) -> float | None:
    return None if v is None else 1e3 * v


def _verdict(c: Mapping[str, Any]) -> str:
    v = c["verdict"]
    word = scorecard.verdict_word(v)
    return "reference" if v is None else ("**NOT met**" if word == "NOT met" else word)


def _chg(c: Mapping[str, Any], key: str) -> str:
    ch = c["ride"][key]["change"]
    return "-" if ch is None else ("inf" if not math.isfinite(ch) else f"{100 * ch:+.1f} %")


def _road_groups(roads: Iterable[str]) -> dict[str, list[str]]:
    """{'ISO 8608 C at 20 m/s' or the event spec: [road specs]} (the seeds of one class and speed)."""
    out: dict[str, list[str]] = {}
    for spec in roads:
        f = spec.split(":")
        key = f"ISO 8608 {f[1]} at {f[2]} m/s" if f[0] == "iso8608" else spec
        out.setdefault(key, []).append(spec)
    return out


def _worst(v: Iterable[float | None]) -> float | None:
    xs = [x for x in v if x is not None]
    return max(xs) if xs else None


def _mean(v: Iterable[float | None]) -> float | None:
    xs = [x for x in v if x is not None]
    return float(np.mean(xs)) if xs else None


def ride_table(pset: str, runs: Mapping[str, Mapping[str, Any]], road: str,
               labels: Mapping[str, str] | None = None) -> list[str]:
    """The ride-first table of one drive on `road` (plant_sim.sim.scorecard): outcome line, then per
    loop the verdict, ride vs passive, and force tracking as reachable error / unreachable share /
    unclipped."""
    card = scorecard.scorecard(pset, runs, road=road)
    labels = labels or LABELS
    md = [scorecard.outcome_line(card), "",
          "| loop | verdict | RMS accel m/s^2 (vs passive) | a_w (Wk) m/s^2 (vs passive) | RMS tyre mm (vs passive) | "
          "RMS travel mm (vs passive) | F err where reachable N | unreachable % of periods | F err unclipped N | "
          "saturation % |", "|---|---|---|---|---|---|---|---|---|---|"]
    for loop, m in runs.items():
        c = card["runs"][loop]
        md.append(f"| {labels.get(loop, loop)} | {_verdict(c)} | {_fmt(m['rms_sprung_accel'], '.3f')} "
                  f"({_chg(c, 'rms_sprung_accel')}) | {_fmt(m.get('rms_wk_accel'), '.3f')} ({_chg(c, 'rms_wk_accel')}) | "
                  f"{_fmt(_mm(m['rms_tire_deflection']), '.2f')} ({_chg(c, 'rms_tire_deflection')}) | "
                  f"{_fmt(_mm(m['rms_susp_travel']), '.2f')} ({_chg(c, 'rms_susp_travel')}) | "
                  f"{_fmt(m.get(L.TRACK_KEY))} | {_fmt(_pc(m.get('reference_unreachable_share')), '.0f')} | "
                  f"{_fmt(m.get('rms_force_error_unclipped'))} | {_fmt(_pc(m.get('saturation_share')), '.0f')} |")
    return md


def ride_outcomes(pset: str, r: Mapping[str, Any]) -> tuple[int, int, int, list[str]]:
    """(met, passive, judged, not-met road specs) of the shipped controller over the nominal drive
    and every road; "passive": not met on a road of the set's passive list, ridden like the passive
    car (scorecard.passive_checks)."""
    drives = dict(r["roads"], **{r["nominal"]["road"]: r["nominal"]["runs"]})
    bad, n, passive = [], 0, 0
    for spec, runs in drives.items():
        card = scorecard.scorecard(pset, runs, road=spec)
        if card["outcome"]["runs"]:
            n += 1
            if card["outcome"]["passive"]:
                passive += 1
            elif not card["outcome"]["met"]:
                bad.append(spec)
    return n - len(bad) - passive, passive, n, bad


def ride_outcome_text(pset: str, r: Mapping[str, Any]) -> str:
    """"met on 3, passive on 1 of 5 drives; NOT met on <roads>" (ride_outcomes)."""
    ok, passive, n, bad = ride_outcomes(pset, r)
    return (f"met on {ok}, passive on {passive} of {n} drives"
            + (f"; NOT met on {', '.join(bad)}" if bad else ""))


LIMITS_HEAD = ["| set | gamma / nominal: min, p5, p50, p95, max (max/min) | oracle TDC error vs gamma: slope (n) | "
               "nominal TDC error N | perfect loop one period late N (x nominal) | ... and extrapolating "
               "the reference N (x nominal) |", "|---|---|---|---|---|---|"]


def _limits_row(pset: str, lim: Mapping[str, Any]) -> str:
    """One row of the limits table (plant_sim.evaluation.limits)."""
    g, d, e = lim["gain_spread"], lim["delay_floor"], lim["error_vs_gain"]
    return (f"| {pset} | {g['min']:.2f}, {g['p5']:.2f}, {g['p50']:.2f}, {g['p95']:.2f}, {g['max']:.2f} "
            f"({g['max_over_min']:.0f}x) | {_fmt(e.get('slope'), '.2f')} ({e['n']}) | "
            f"{d['nominal_tdc_error_N']:.1f} | {d['one_period_late_N']:.1f} "
            f"(x{d['one_period_late_over_nominal']:.1f}) | {d['extrapolated_N']:.1f} "
            f"(x{d['extrapolated_over_nominal']:.1f}) |")


def _pc(v: float | None) -> float | None:
    return None if v is None else 100.0 * v


# ------------------------------------------------------------------------------------ docs block
def doc_results(results: Mapping[str, Any]) -> str:
    """The numbers block of docs/evaluation.md (between its results markers)."""
    g = results.get("git", {})
    md = [f"From `make report` ({results['form']} form, {results['runtime_s']:.0f} s on this machine, "
          f"{results.get('execution', {}).get('runner', '2 jobs')}), "
          f"git {g.get('head')}" + (f" with uncommitted {', '.join(g['modified'])}" if g.get("modified") else "")
          + ". Full tables: build/report/report.md.", "",
          "### Ride against the passive car (plant_sim.sim.scorecard, plant_sim/sim/ride_targets.toml)", ""]
    for pset, r in results["sets"].items():
        md.append(f"- **{pset}**: the shipped controller (TDC, core) against the ride target on the nominal "
                  f"plant's drives: {ride_outcome_text(pset, r)}.")
    md += ["", "### Force-loop targets (error where the reference was reachable, loops.TRACK_KEY)", "",
          "| set: subset | n | TDC nominal N | TDC p95 N | p95/nominal (<= 2) | as % of the reachable reference: "
          "nominal, p95, ratio (<= 2) | open loop p95 N (TDC <= half) | PI p95 N (TDC below) | TDC unstable / went passive |",
          "|---|---|---|---|---|---|---|---|---|"]
    for pset, t in results["targets"].items():
        for subset in (s for s in SUBSETS if s in t):
            d = t[subset]
            md.append(f"| {pset}: {SUBSETS[subset]} | {d['n']} | {_fmt(d['tdc_nominal'])} | {_fmt(d['tdc_p95'])} | "
                      f"{_fmt(_ratio(d['tdc_p95'], d['tdc_nominal']), '.2f')} {_ok(d['p95_le_2x_nominal'])} | "
                      f"{_fmt(_pc(d.get('tdc_nominal_rel')), '.1f')} %, {_fmt(_pc(d.get('tdc_p95_rel')), '.1f')} %, "
                      f"{_fmt(_ratio(d.get('tdc_p95_rel'), d.get('tdc_nominal_rel')), '.2f')} "
                      f"{_ok(d.get('p95_rel_le_2x_nominal_rel'))} | "
                      f"{_fmt(d['open_loop_p95'])} {_ok(d['p95_le_half_open_loop'])} | {_fmt(d['pi_p95'])} "
                      f"{_ok(d['p95_lt_pi'])} | {_up(d)} |")
    md.append("")
    for pset, t in results["targets"].items():
        md.append(f"- {pset}: no TDC instability inside the declared range "
                  f"{_ok(t['no_instability_inside_declared_range'])}; without extra delay (the written "
                  f"condition's scope) {_ok(t.get('no_instability_inside_declared_range_no_extra_delay'))}; "
                  f"no fail-safe (OSC_PERSISTS) inside it {_ok(t.get('no_failsafe_inside_declared_range'))}; "
                  f"every instability predicted {_ok(t.get('every_instability_predicted'))}; measured boundary "
                  f"{_fmt(100 * t['boundary_rel_diff'] if t['boundary_rel_diff'] is not None else None, '+.1f')} % "
                  f"from the formula (tolerance {100 * t.get('boundary_tolerance', 0.05):.0f} %) "
                  f"{_ok(t['boundary_matches_formula'])}; the formula on the safe side of every measured "
                  f"boundary without extra delay {_ok(t.get('formula_on_safe_side'))}"
                  + (f" (not at: {', '.join(t['formula_not_safe_at'])})" if t.get("formula_not_safe_at") else "")
                  + f"; {_monitor_roads(t)} "
                  f"{_ok(t.get('monitor_quiet_on_nominal_roads'))}.")
    md += ["", "### What any loop is up against (plant_sim/evaluation/limits.py)", ""] + LIMITS_HEAD
    md += [_limits_row(pset, r["limits"]) for pset, r in results["sets"].items() if "limits" in r]
    md += ["", "### Nominal drive (ISO 8608 C, 20 m/s): ride against the passive car first", ""]
    for pset, r in results["sets"].items():
        md += [f"**{pset}**, {r['nominal']['road']}:", ""] + ride_table(pset, r["nominal"]["runs"], r["nominal"]["road"]) + [""]
    seeds = results.get("options", {}).get("road_seeds")
    md += ["", "### Roads and speeds (nominal plant, road seeds never used to tune: "
           f"{', '.join(str(x) for x in seeds) if seeds else '5'}): TDC ride verdict, comfort a_w "
           "(ISO 2631-1 Wk, m/s^2, mean over the seeds) and peak tyre deflection (mm, worst)", "",
           "| set | road | TDC ride target met (seeds) | TDC worst accel / tyre vs passive | passive | LQR ideal | TDC | "
           "open loop | PI | TDC peak tyre / passive |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for pset, r in results["sets"].items():
        for grp, specs in _road_groups(r["roads"]).items():
            cards = [scorecard.scorecard(pset, r["roads"][s], road=s)["runs"].get("tdc") for s in specs]
            cards = [c for c in cards if c]
            met = sum(bool(c["verdict"] and c["verdict"]["met"]) for c in cards)
            wa = _worst([c["ride"]["rms_sprung_accel"]["change"] for c in cards])
            wt = _worst([c["ride"]["rms_tire_deflection"]["change"] for c in cards])
            aw = [_fmt(_mean([r["roads"][s].get(lp, {}).get("rms_wk_accel") for s in specs]), ".3f")
                  for lp in ("passive", "lqr_ideal", "tdc", "open_loop", "pi")]
            pk = _worst([r["roads"][s].get("tdc", {}).get("max_abs_tire_deflection") for s in specs])
            pp = _worst([r["roads"][s].get("passive", {}).get("max_abs_tire_deflection") for s in specs])
            md.append(f"| {pset} | {grp} | {met} of {len(cards)} | {_fmt(_pc(wa), '+.1f')} % / {_fmt(_pc(wt), '+.1f')} % | "
                      + " | ".join(aw) + f" | {_fmt(_mm(pk), '.1f')} / {_fmt(_mm(pp), '.1f')} |")
    md += ["", "### Where the TDC goes unstable", "",
           "| set | swept | extra delay | bound by the formula (x nominal) | measured on the core | diff | "
           "kappa_crit | nominal plant |", "|---|---|---|---|---|---|---|---|"]
    for pset, r in results["sets"].items():
        b = r["boundary"]
        for k, v in b.items():
            if isinstance(v, dict):
                md.append(f"| {pset} | {v.get('parameter', k)} | {v.get('delay', '-')} | {_fmt(v.get('formula'), '.3f')} | "
                          f"{_fmt(v.get('measured'), '.3f')} | {_fmt(_pc(v.get('rel_diff')), '+.1f')} % | "
                          f"{_fmt(v.get('kappa_critical'), '.3f')} | {v.get('nominal_plant') or v.get('note', '-')} |")
    md.append("")
    for pset, r in results["sets"].items():
        st = r["sweep"]["stats"]
        c = st["tdc_prediction_vs_probe"]
        b = r["boundary"]
        rv = r["robust_variant"]
        md.append(f"- **{pset}**: the compiled law (g = {b['g_V_per_N']:.4g} V/N, phi_hat = {b.get('phi_hat', 1.0):.3g}) "
                  f"is stable for gamma_eff < {b['gamma_eff_critical_N_per_V']:.4g} N/V (declared gamma_max "
                  f"{b['declared_gamma_max_N_per_V']:.4g}); {_fmt(_pc(st['tdc_predicted_unstable_share']), '.0f')} % of "
                  f"the sweep box is beyond it. Prediction vs the probe on the core: {c['tp']} unstable/unstable, "
                  f"{c['tn']} stable/stable, {c['fp']} unstable but predicted stable, {c['fn']} predicted unstable "
                  f"but stable in the probe. Inside the declared range, unstable with 0 / 1 extra sample of delay: "
                  f"{st['inside_declared_range_unstable_by_delay']['0']} / "
                  f"{st['inside_declared_range_unstable_by_delay']['1']}. Robust variant (B_hat x{rv['b_hat_factor']:.2f}): "
                  f"{st['tdc_robust']['all']['unstable']} unstable cases, nominal error "
                  f"{_fmt(st['tdc_robust']['all']['nominal'])} N vs {_fmt(st['tdc']['all']['nominal'])} N.")
    return "\n".join(md)


def _ok(b: object) -> str:
    return "(met)" if b else "(NOT met)"


def readme_results(results: Mapping[str, Any]) -> str:
    """The evaluation block of README.md (between its summary markers): the headline numbers."""
    g = results.get("git", {})
    md = [f"From `make report` ({results['form']} form, git {g.get('head')}); method and full tables in "
          "[docs/evaluation.md](docs/evaluation.md). Ride first (plant_sim.sim.scorecard): the shipped "
          "controller against the passive car on the nominal plant's drives.", ""]
    for pset, r in results["sets"].items():
        tc = scorecard.scorecard(pset, r["nominal"]["runs"], road=r["nominal"]["road"])["runs"]["tdc"]
        md.append(f"- **{pset}**: ride target {ride_outcome_text(pset, r)}; nominal drive accel "
                  f"{_chg(tc, 'rms_sprung_accel')}, a_w {_chg(tc, 'rms_wk_accel')}, tyre "
                  f"{_chg(tc, 'rms_tire_deflection')} vs passive -> {_verdict(tc)}.")
    md += ["", "Force loop: error where the reference was reachable (N), share of periods where it was not, "
           "unclipped error (N).", "",
           "| set | nominal plant, 10 s drive, TDC force loop (scheduler off) / open loop / PI: reachable error N; unreachable %; unclipped N "
           "| TDC p95 over the whole box, N (x the "
          "nominal plant on the sweep road), unstable cases | inside the declared range, no extra delay | "
          "TDC with B_hat matched to each case (oracle), no extra delay | perfect loop one period late | "
          "instability boundary in plant gain: formula / measured |",
          "|---|---|---|---|---|---|---|"]
    for pset, r in results["sets"].items():
        t = results["targets"][pset]
        runs = r["nominal"]["runs"]
        lps = _force_loops(runs)
        nom = (" / ".join(_fmt(runs[lp].get(L.TRACK_KEY)) for lp in lps) + "; "
               + " / ".join(_fmt(_pc(runs[lp].get("reference_unreachable_share")), ".0f") for lp in lps) + "; "
               + " / ".join(_fmt(runs[lp].get("rms_force_error_unclipped"), ".0f") for lp in lps))
        a, d = t["all"], t["inside_declared_range_no_extra_delay"]
        o = t.get("oracle_no_extra_delay")
        lim = r.get("limits", {}).get("delay_floor")
        bf = r["boundary"].get("flow_gain_factor_d0", {})
        md.append(f"| {pset} | {nom} | {_fmt(a['tdc_p95'])} (x{_fmt(_ratio(a['tdc_p95'], a['tdc_nominal']), '.1f')}), "
                  f"{a['tdc_unstable_cases']} of {a['n']} ({_fmt(a.get('tdc_passive_cases'), 'd')} went passive) | "
                  f"x{_fmt(_ratio(d['tdc_p95'], d['tdc_nominal']), '.2f')}, "
                  f"{d['tdc_unstable_cases']} unstable of {d['n']} | "
                  + (f"x{_fmt(_ratio(o['tdc_p95'], o['tdc_nominal']), '.2f')}" if o else "-") + " | "
                  + (f"x{lim['one_period_late_over_nominal']:.1f}" if lim else "-") + " | "
                  f"x{_fmt(bf.get('formula'), '.3f')} / x{_fmt(bf.get('measured'), '.3f')} |")
    return "\n".join(md)


DOC_BLOCKS: dict[str, Callable[[Mapping[str, Any]], str]] = {"results": doc_results, "summary": readme_results}


class DocError(ValueError):
    """A Markdown file given to write_doc has no generated block to rewrite."""


def write_doc(results: Mapping[str, Any], path: str | Path) -> None:
    """Rewrite every generated block found in a Markdown file: between
    <!-- NAME:begin (python -m plant_sim.evaluation --rerender --doc) --> and <!-- NAME:end -->,
    NAME in DOC_BLOCKS. A file without any block raises DocError (nothing would be written)."""
    p = Path(path)
    text = p.read_text()
    found = 0
    for name, render in DOC_BLOCKS.items():
        a = f"<!-- {name}:begin (python -m plant_sim.evaluation --rerender --doc) -->"
        b = f"<!-- {name}:end -->"
        if a in text and b in text:
            text = text[:text.index(a)] + f"{a}\n{render(results)}\n{b}" + text[text.index(b) + len(b):]
            found += 1
    if not found:
        raise DocError(f"{path}: no generated-block markers to rewrite; valid blocks: "
                       + ", ".join(f"<!-- {n}:begin ... --> .. <!-- {n}:end -->" for n in DOC_BLOCKS))
    p.write_text(text)
