"""Offline closed loop (`make sim`): passive vs ideal-force LQR vs LQR through the hydraulic actuator
with (a) the open-loop static inverse ("TDC OFF") and (b) the shipped controller: the TDC force loop
with the active/passive mode scheduler (float golden model), and (c) `failsafe`: the ECU's safe
state from t = 0 (valve at 0 V, bypass commanded open, the strut on its passive path).

    python -m plant_sim.sim --params seed --out build/sim [--road iso8608:C:20:10:1] [--no-plots]

All runs use the same road and the same sensor noise seed. Controllers see the sensor measurements
(plant_sim.physics.sensors: noise, bias, quantisation to the DBC scales), never the true state. Ride metrics
are RMS of the true plant signals (sprung acceleration, suspension travel x1, tyre deflection x3)
over all samples; force tracking and saturation are defined in plant_sim.sim.metrics.

Per control period k (t = k T):  measure -> controller step -> plant.step(u, zr_dot[k], bypass_open)
with bypass_open = not controller.strut_active (the scheduler's request; always closed for the
open loop and the ideal actuator).
"""
from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from plant_sim import console
from plant_sim.control import design
from plant_sim.sim import metrics, response, scorecard
from plant_sim.sim.plots import EVENT_WINDOW_S, pyplot, save_figure
from plant_sim.control.estimator import Estimator, estimator_design
from plant_sim.control.golden import GoldenController
from plant_sim.control.lqg import FixedLqgController, GoldenLqgController
from plant_sim.physics.params import Params, load_params
from plant_sim.physics.plant import Plant
from plant_sim.physics.roads import Road, event_start, from_spec
from plant_sim.physics.sensors import Sensors, StrutFault, StrutSensors

DEFAULT_ROAD = "iso8608:C:20:10:1"
RUNS = ("passive", "lqr_ideal", "open_loop", "tdc", "failsafe")
# closed on the state estimate from the strut's own sensors: the shipped law (golden
# model, plant_sim.control.lqg) and the ideal-force LQR
ESTIMATED_RUNS = ("lqg", "lqg_ideal", "lqg_fx")   # lqg_fx: the fixed-point estimator (est_golden)
ECU_PATH = "lqg_fx"   # the firmware's path in golden models: readings -> bit-exact estimate -> law
SENSOR_SEED = 7


PROGRESS_EVERY_S = 1.0      # simulated seconds per progress update


def closed_loop(params: Params, road: Road, run: str, config: dict[str, Any] | None = None,
                sensor_seed: int = SENSOR_SEED, progress: bool = False, x0: Sequence[float] | None = None,
                round_inputs: Callable[[np.ndarray, float], tuple[np.ndarray, float]] | None = None,
                controller: Any = None, extra_delay: int = 0,
                estimator: dict[str, Any] | None = None,
                strut_faults: Sequence[StrutFault] = ()) -> dict[str, Any]:
    """One closed-loop drive. run: passive | lqr_ideal | lqr_ideal_limited | open_loop | tdc |
    lqg | lqg_ideal | lqg_fx, or any other name with `controller` given. lqg / lqg_ideal / lqg_fx:
    the controller sees only the strut's sensors (StrutSensors, same sensor seed) through the
    estimator (lqg_fx: the fixed-point one, plant_sim.control.est_golden); the result then also
    has x_est (n x 8, the a-posteriori estimate the controller used) and strut_meas (n x 5, the
    readings: body, wheel acceleration, travel, pressure A, B).
    Returns a dict of per-sample arrays (length
    n = len(road); F and the true state also at n).
    round_inputs: optional callable turning the measured (x, F) into the exact values the
    controller sees (the golden-vector writer passes its CSV formatter here).
    controller: the force loop for the hydraulic actuator instead of the golden model of `run`:
    any object with step(x_meas, F_meas) -> (r, u) and the attributes saturated, r_saturated
    (plant_sim.evaluation.loops gives the firmware core, the PI loop, ...).
    extra_delay: the valve gets each command this many periods late (an uncertainty the
    controller was not designed for). A drive whose force diverges stops there (NaN after).
    estimator: the estimator design lqg / lqg_ideal use (plant_sim.control.estimator's dict;
    default: designed for `params`), e.g. one designed for the nominal sensors on a plant whose
    sensors differ.
    strut_faults: faults of the strut's sensor parts (plant_sim.physics.sensors.StrutFault) for
    lqg / lqg_ideal / lqg_fx: the readings the estimator gets from their onsets on."""
    n = len(road)
    dt = road.dt
    hydraulic = controller is not None or run in ("open_loop", "tdc", "failsafe", "lqg", "lqg_fx")
    failsafe = controller is None and run == "failsafe"
    plant = Plant(params, dt=dt, actuator="hydraulic" if hydraulic else "ideal")
    # the safe state from the start: a normally-open bypass is open with the ECU unpowered
    plant.reset(x0=None if x0 is None else np.asarray(x0, float),
                bypass_opening=1.0 if failsafe else 0.0)
    sens = Sensors(params.sensors, seed=sensor_seed)
    if config is None and run != "passive":
        config = design.controller_config(params)
    law: dict[str, Any] = config or {}     # only the passive run has no controller config
    ctl = controller
    strut_sens: StrutSensors | None = None
    est: Estimator | None = None
    if controller is None and run in ESTIMATED_RUNS:
        strut_sens = StrutSensors(params, seed=sensor_seed, T=dt, faults=strut_faults)
        design_est = estimator if estimator is not None else estimator_design(params, T=dt)
        if run == "lqg":
            ctl = GoldenLqgController(dict(law, mode="tdc"), design_est)
            est = ctl.estimator
        elif run == "lqg_fx":     # the ECU's path: the law's own mode (the vectors run both)
            ctl = FixedLqgController(dict(law, mode=law.get("mode", "tdc")), design_est, params,
                                     round_inputs=round_inputs)
            est = Estimator(design_est)      # not run: sizes the x_est record
        else:
            est = Estimator(design_est)
    elif ctl is None and hydraulic and not failsafe:
        ctl = GoldenController(dict(law, mode=run))
    # a controller that reads the strut's sensors (the ECU's path: the firmware core through
    # plant_sim.control.fxcore, FixedLqgController) gets their readings, as on the bus
    reads_strut = bool(getattr(ctl, "reads_strut", False))
    if reads_strut and strut_sens is None:
        strut_sens = StrutSensors(params, seed=sensor_seed, T=dt)
    x_est = np.full((n, len(est.z)), np.nan) if est is not None else None
    # the strut's readings the estimator got: body, wheel accel, travel, pressure A, B (SI)
    strut_rec = np.full((n, 5), np.nan) if strut_sens is not None else None
    # ... and in counts, as the bus carries them (the ECU's path only)
    counts_rec = np.zeros((n, 5), np.int64) if isinstance(ctl, FixedLqgController) else None
    K = np.asarray(config["K"], float) if config is not None else np.zeros(4)
    f_lim = float(config["force_limit_N"]) if config is not None else 0.0
    v_max = float(params.actuator.v_max)
    xs = np.full((n + 1, 4), np.nan)
    F = np.full(n + 1, np.nan)
    acc = np.full(n, np.nan)
    xm_rec = np.empty((n, 4))
    Fm_rec = np.empty(n)
    r_rec = np.zeros(n)
    u_rec = np.zeros(n)
    ua_rec = np.zeros(n)
    r_sat = np.zeros(n, bool)
    v_sat = np.zeros(n, bool)
    p_sat = np.zeros(n, bool)
    strut = np.zeros(n, bool)
    bypass = np.zeros(n)
    zrd = road.zr_dot
    pending = [0.0] * extra_delay
    prog = console.progress(n, f"{run:<10s}", enabled=progress)
    prog_every = max(1, int(round(PROGRESS_EVERY_S / dt)))
    xs[0] = plant.x
    F[0] = plant.force
    for k in range(n):
        m = sens.measure(plant)
        x_m, F_m = m.x, m.force
        if round_inputs is not None and not reads_strut:
            x_m, F_m = round_inputs(x_m, F_m)
        xm_rec[k] = x_m
        Fm_rec[k] = F_m
        bypass_open = False
        ym = strut_sens.measure(plant) if strut_sens is not None else None
        if strut_rec is not None and ym is not None:
            strut_rec[k] = (*ym.y, ym.pressure_a, ym.pressure_b)
        if reads_strut and ym is not None:
            r, u = ctl.step_strut(ym)
            if isinstance(ctl, FixedLqgController):
                # what the law got: x_hat and the measured force (the vectors' inputs)
                xm_rec[k], Fm_rec[k] = ctl.x_in, ctl.f_in
                assert counts_rec is not None and x_est is not None  # set with the controller
                counts_rec[k] = ctl.counts
                x_est[k] = ctl.x_hat
            bypass_open = not getattr(ctl, "strut_active", True)
            strut[k] = not bypass_open
            r_rec[k] = r
            r_sat[k] = ctl.r_saturated
            v_sat[k] = ctl.saturated or abs(u) >= v_max
        elif ym is not None:
            if run == "lqg_ideal":
                assert est is not None and x_est is not None    # both set with strut_sens above
                x_est[k] = est.update(ym.y, ym.force)
                u = -float(K @ est.x)
                est.predict(u)         # the ideal actuator applies u over the period exactly
                r_rec[k] = u
            else:
                assert x_est is not None                        # set with strut_sens above
                r, u = ctl.step(ym.y, ym.force)
                x_est[k] = ctl.x_hat
                bypass_open = not ctl.strut_active
                strut[k] = not bypass_open
                r_rec[k] = r
                r_sat[k] = ctl.r_saturated
                v_sat[k] = ctl.saturated or abs(u) >= v_max
        elif run == "passive":
            u = 0.0
        elif failsafe:
            u, bypass_open = 0.0, True
        elif run == "lqr_ideal":
            u = -float(K @ x_m)
            r_rec[k] = u
        elif run == "lqr_ideal_limited":
            raw = -float(K @ x_m)
            u = min(max(raw, -f_lim), f_lim)
            r_rec[k] = u
            r_sat[k] = u != raw
        else:
            r, u = ctl.step(x_m, F_m)
            bypass_open = not getattr(ctl, "strut_active", True)
            strut[k] = not bypass_open
            r_rec[k] = r
            r_sat[k] = ctl.r_saturated
            v_sat[k] = ctl.saturated or abs(u) >= v_max
        u_rec[k] = u
        if extra_delay:
            pending.append(u)
            u = pending.pop(0)
        ua_rec[k] = u
        plant.step(u, zrd[k], bypass_open)
        bypass[k] = plant.bypass_opening if hydraulic else 0.0
        p_sat[k] = plant.saturated if hydraulic else False
        acc[k] = plant.sprung_accel
        xs[k + 1] = plant.state
        F[k + 1] = plant.force
        if (k + 1) % prog_every == 0:
            prog.update(prog_every)
        if not math.isfinite(F[k + 1]):
            xs[k + 1:] = np.nan
            F[k + 1:] = np.nan
            acc[k:] = np.nan
            break
    prog.update(n % prog_every)
    prog.close()
    sat = r_sat | v_sat | p_sat
    return dict(run=run, t=np.arange(n + 1) * dt, dt=dt, x=xs, F=F, accel=acc, x_meas=xm_rec,
                F_meas=Fm_rec, r=r_rec, u=u_rec, u_applied=ua_rec, sat=sat, r_sat=r_sat,
                v_sat=v_sat, p_sat=p_sat, strut_active=strut, bypass_opening=bypass, events=dict(plant.events),
                sensor_clips=dict(sens.saturation_counts, **(strut_sens.saturation_counts
                                                              if strut_sens is not None else {})),
                config=config, **({} if x_est is None else {"x_est": x_est}),
                **({} if strut_rec is None else {"strut_meas": strut_rec}),
                **({} if counts_rec is None else {"strut_counts": counts_rec}))


def run_metrics(params: Params, res: Mapping[str, Any]) -> dict[str, Any]:
    x = res["x"][1:]
    m: dict[str, Any] = dict(metrics.ride(res["accel"], x[:, 0], x[:, 2]))
    vrel = res["x"][:, 1] - res["x"][:, 3]
    ft: dict[str, Any]
    if res["run"] in ("passive", "failsafe"):   # no force reference to track
        ft = dict(rms_force_error=None, rms_force_error_unclipped=None,
                  rms_force_error_undelayed=None, rms_force_error_rel=None,
                  rms_force_ref_clipped=None, reference_unreachable_share=None)
    elif res["run"].startswith("lqr_ideal"):
        # the ideal actuator delivers r(k) over period k exactly: F(k+1) = r(k)
        ft = dict(metrics.force_tracking(params.actuator, res["r"], res["F"], vrel, res["t"][1]))
        ft["reference_unreachable_share"] = 0.0
        ft["rms_force_error"] = ft["rms_force_error_unclipped"]
        ft["rms_force_error_rel"] = (ft["rms_force_error"] / metrics.rms(res["r"])
                                     if metrics.rms(res["r"]) > 0 else None)
    else:   # over the periods the force loop ran (the scheduler's passive ones track nothing)
        ft = metrics.force_tracking(params.actuator, res["r"], res["F"], vrel, res["t"][1],
                                    active=res["strut_active"])
    m.update(ft)
    m.update(
        saturation_share=float(np.mean(res["sat"])),
        valve_saturation_share=float(np.mean(res["v_sat"])),
        reference_saturation_share=float(np.mean(res["r_sat"])),
        plant_limit_share=float(np.mean(res["p_sat"])),
        rms_force=metrics.rms(res["F"][1:]),
        rms_force_ref=metrics.rms(res["r"]) if res["run"] != "passive" else None,
        rms_valve_voltage=metrics.rms(res["u"]) if res["run"] in ("open_loop", "tdc") else None,
        max_abs_susp_travel=float(np.max(np.abs(x[:, 0]))),
        plant_events=res["events"],
        sensor_clips={k: v for k, v in res["sensor_clips"].items() if v},
        strut_active_share=float(np.mean(res["strut_active"])),
        mean_bypass_opening=float(np.mean(res["bypass_opening"])),
    )
    return m


def simulate(pset: str = "seed", road_spec: str = DEFAULT_ROAD, runs: Sequence[str] = RUNS,
             progress: bool = True, config: dict[str, Any] | None = None
             ) -> tuple[Params, Road, dict[str, Any], dict[str, Any], dict[str, Any]]:
    params = load_params(pset)
    road = from_spec(road_spec)
    cfg = config or design.controller_config(params)
    results, mets = {}, {}
    for run in runs:
        res = closed_loop(params, road, run, None if run == "passive" else cfg, progress=progress)
        results[run] = res
        mets[run] = run_metrics(params, res)
    return params, road, cfg, results, mets


def road_info(road: Road) -> dict[str, Any]:
    d = dict(spec=road.spec, dt=road.dt, duration_s=len(road) * road.dt,
             rms_height=metrics.rms(road.zr - np.mean(road.zr)),
             rms_velocity=metrics.rms(road.zr_dot))
    f = road.spec.split(":")
    if f[0] == "iso8608" and len(f) >= 4:
        d.update(kind="iso8608", road_class=f[1], speed_mps=float(f[2]),
                 seed=int(f[4]) if len(f) > 4 else 0)
    return d


def summary(pset: str, road: Road, cfg: Mapping[str, Any], mets: Mapping[str, Any]) -> dict[str, Any]:
    """metrics.json: road, runs (every run's metrics), the ride-first scorecard
    (plant_sim.sim.scorecard: change vs passive, one verdict per run, the outcome of the shipped
    controller), relative_to_passive and accel_reduction_retained as before."""
    card = scorecard.scorecard(pset, mets, road=road.spec)
    out = {"road": road_info(road), "params": pset, "runs": mets,
           "scorecard": scorecard.compact(card),
           "controller": {k: cfg[k] for k in design.CONFIG_KEYS},
           "design": cfg.get("design"), "rho": cfg.get("rho")}
    if mets.get("passive"):
        keys = ("rms_sprung_accel", "rms_wk_accel", "rms_susp_travel", "rms_tire_deflection")
        out["relative_to_passive"] = {run: {k: c["ride"][k]["change"] for k in keys}
                                      for run, c in card["runs"].items() if run != "passive"}
        out["accel_reduction_retained"] = {run: c["accel_reduction_retained"]
                                           for run, c in card["runs"].items() if run != "passive"}
    return out


def table(summ: Mapping[str, Any]) -> str:
    """The printed result: the scorecard (ride vs passive and the verdicts first, then force
    tracking as reachable error / unreachable share / unclipped error), then saturation."""
    card = summ["scorecard"]
    lines = [f"params={summ['params']}  road={summ['road']['spec']}",
             scorecard.format_card(card, where="make sim")]
    sat = [f"{run} {100 * m['saturation_share']:.1f} % (valve {100 * m['valve_saturation_share']:.1f} %)"
           for run, m in summ["runs"].items() if run != "passive"]
    lines.append("saturation: " + ", ".join(sat))
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ plots
def plots(outdir: Path, params: Params, road: Road, cfg: dict[str, Any], results: Mapping[str, Any],
          mets: Mapping[str, Any]) -> list[Path]:
    from scipy import signal
    plt = pyplot()

    outdir = Path(outdir)
    files = []
    f = np.logspace(-1, math.log10(60), 400)
    lin = response.linear_responses(params, cfg, f)
    fs = 1.0 / road.dt
    nper = 2048
    colors = {"passive": "k", "lqr_ideal": "C0", "open_loop": "C3", "tdc": "C2", "failsafe": "C4",
              "closed_loop": "C2"}
    db = response.db

    fig, ax = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    for curve, (h_acc, h_tyre) in lin.items():
        ls = ":" if curve == "closed_loop" else "-"
        for a, h in zip(ax, (h_acc, h_tyre)):
            a.semilogx(f, db(h), ls, color=colors[curve], lw=2, label=response.LABELS[curve])
    for run, res in results.items():
        zr = road.zr - np.mean(road.zr)
        fw, pxx = signal.welch(zr, fs, nperseg=nper)
        _, pxa = signal.csd(zr, res["accel"], fs, nperseg=nper)
        _, pxt = signal.csd(zr, res["x"][1:, 2], fs, nperseg=nper)
        sel = (fw > 0.3) & (fw <= 57)
        ax[0].semilogx(fw[sel], db(pxa[sel] / pxx[sel]), "--", color=colors.get(run, None),
                       lw=1, label=f"{run} (sim, Welch H1)")
        ax[1].semilogx(fw[sel], db(pxt[sel] / pxx[sel]), "--", color=colors.get(run, None),
                       lw=1, label=f"{run} (sim, Welch H1)")
    ax[0].set_ylabel("|zs''/zr|  (dB re 1 1/s²)")
    ax[0].set_title(f"Sprung acceleration per road height  ({params.name}, {road.spec})")
    ax[1].set_ylabel("|(zu-zr)/zr|  (dB)")
    ax[1].set_title("Tyre deflection per road height (the simulated plant's tyre lifts off the road, "
                    "the linear model's never does)", fontsize=9)
    ax[1].set_xlabel("frequency (Hz)")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    files.append(save_figure(fig, outdir / "frequency_response.png", dpi=110))

    # windows: around the event on a bump or pothole, inside the drive on an uneven road
    start = event_start(road)
    track_window = (start, start + 0.5) if start is not None else (2.0, 2.5)
    trace_window = ((start + EVENT_WINDOW_S[0], start + EVENT_WINDOW_S[1]) if start is not None
                    else (2.0, 4.0))

    # force tracking
    t0, t1 = track_window
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for i, run in enumerate(("open_loop", "tdc")):
        if run not in results:
            continue
        res = results[run]
        t = res["t"]
        n = len(res["r"])
        sel = (t[:n] >= t0) & (t[:n] < t1)
        rc = metrics.clipped_reference(params.actuator, res["r"], res["F"], res["x"][:, 1] - res["x"][:, 3],
                                       road.dt)
        ax[i].plot(t[:n][sel] + road.dt, res["r"][sel], "C0-", lw=1, label="reference r(k) (drawn at k+1)")
        ax[i].plot(t[:n][sel] + road.dt, rc[sel], "C1:", lw=1.2, label="r clipped to reachable")
        ax[i].plot(t[1:n + 1][sel], res["F"][1:n + 1][sel], "C3-", lw=1, label="actuator force F(k+1)")
        m = mets[run]
        ax[i].set_title(f"{run}: error where reachable {m['rms_force_error_reachable']:.0f} N, "
                        f"unreachable {100 * m['reference_unreachable_share']:.0f} % of periods, "
                        f"unclipped {m['rms_force_error_unclipped']:.0f} N")
        ax[i].set_ylabel("force (N)")
        ax[i].legend(fontsize=7, loc="upper right")
        ax[i].grid(alpha=0.3)
    ax[-1].set_xlabel("t (s)")
    files.append(save_figure(fig, outdir / "force_tracking.png", dpi=110))

    # time traces
    t0, t1 = trace_window
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for run, res in results.items():
        t = res["t"][1:]
        sel = (t >= t0) & (t < t1)
        c = colors.get(run)
        ax[0].plot(t[sel], res["accel"][sel], color=c, lw=0.8, label=run)
        ax[1].plot(t[sel], 1e3 * res["x"][1:, 0][sel], color=c, lw=0.8, label=run)
        ax[2].plot(t[sel], 1e3 * res["x"][1:, 2][sel], color=c, lw=0.8, label=run)
        if run != "passive":
            ax[3].plot(t[sel], res["F"][1:][sel], color=c, lw=0.8, label=run)
    for a, lab in zip(ax, ("sprung accel (m/s^2)", "susp travel (mm)", "tyre defl (mm)", "force (N)")):
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="upper right", ncol=4)
    ax[-1].set_xlabel("t (s)")
    ax[0].set_title(f"Time traces ({params.name}, {road.spec})")
    files.append(save_figure(fig, outdir / "time_traces.png", dpi=110))
    return files


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim sim", description=__doc__.split("\n")[0])
    ap.add_argument("--params", default="seed")
    ap.add_argument("--out", default="build/sim")
    ap.add_argument("--road", default=DEFAULT_ROAD, help="road spec (plant_sim.physics.roads.from_spec)")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    ap.add_argument("--extra", action="store_true", help="also run LQR ideal with the force limit")
    a = ap.parse_args(argv)
    runs = RUNS + (("lqr_ideal_limited",) if a.extra else ())
    try:        # a bad --params / --road: one line before anything runs
        load_params(a.params)
        from_spec(a.road)
    except console.USER_ERRORS as e:
        return console.fail("plant-sim sim", e)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if not a.quiet:
        print(f"sim: params={a.params} road={a.road} -> {out}", file=sys.stderr)
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        params, road, cfg, results, mets = simulate(a.params, a.road, runs, progress=not a.quiet)
    clipped = sorted({str(w.message).split(":")[0] for w in caught})
    if clipped:
        print("sim: sensor values clipped to their CAN signal range in some runs: "
              + ", ".join(clipped) + " (counts in metrics.json runs.*.sensor_clips)", file=sys.stderr)
    summ = summary(params.name, road, cfg, mets)
    (out / "metrics.json").write_text(json.dumps(summ, indent=2, default=float) + "\n")
    print(table(summ))
    if not a.no_plots:
        files = plots(out, params, road, cfg, results, mets)
        print("plots: " + ", ".join(str(p) for p in files))
    print(f"metrics: {out / 'metrics.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
