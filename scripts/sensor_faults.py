#!/usr/bin/env python3
"""Strut-sensor faults offline (issue 17, docs/sensor-monitor.md): the golden sensor monitor
(plant_sim.control.sens_golden, bit-exact with firmware/core/sens.c) on closed-loop drives of the
estimated-state controller on the fixed-point estimate (closed_loop run lqg_fx), its inputs the
strut readings as counts and the bias estimates of the bit-exact estimator (est.c) on them.

    .venv/bin/python scripts/sensor_faults.py                       # every set, road seeds 11-15
    .venv/bin/python scripts/sensor_faults.py --sets seed --seeds 11 --workers 2
    .venv/bin/python scripts/sensor_faults.py --faults-only | --clean-only [--json FILE]
    .venv/bin/python scripts/sensor_faults.py --faults-only --channels pressure_a pressure_b

1. Fault-free drives must not trip: scripts/ride_matrix.py's untuned roads (ISO 8608 A-D x
   10/20/30 m/s x road seeds, bump and pothole at 10/20 m/s), every drive with the rated worst
   biases of [strut_sensors], plus 60 s drives with both accelerometer biases at + and - the
   rated worst value (scripts/lqg_matrix.py's drift road). Printed: trips, and per channel the
   largest repeat run, rail run and |bias estimate| / rated against the thresholds; for the chamber
   pressures the largest |pA + pB - Ps| and the longest run beyond its limit.
2. Each fault (stuck, dropout to 0 and to the rail, saturated, drift at two rates) on each channel
   (the pressures drift at 10 and 1 x their rated bias per s: at 0.1 x the sum needs ~80 s),
   onset 4 s into an untuned road: the latency to the verdict against the monitor's bound
   (plant_sim.hil.strut_faults.detect_latency_ms), the reason, and the times the supervisor's
   existing reaction then gives (plant_sim.hil.rig BOUND_* with the latency in place of the RX
   timeout): status flag, strut passive, valve at 0 V. Also the largest force difference against
   the fault-free drive between the onset and the verdict.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import lqg_matrix  # noqa: E402
import ride_matrix as rm  # noqa: E402
from plant_sim.control.sens_golden import DRIFT_PSUM, N_CH, SENS_FAULT, WHY_NAMES, SensorMonitor  # noqa: E402
from plant_sim.control.sens_monitor import CHANNELS, N_BIAS, PRESSURES, describe, thresholds, to_fixed  # noqa: E402
from plant_sim.control.sens_vectors import monitor_inputs  # noqa: E402
from plant_sim.hil import rig  # noqa: E402
from plant_sim.hil import strut_faults as sf  # noqa: E402
from plant_sim.physics.params import Params, load_params, param_sets  # noqa: E402
from plant_sim.physics.roads import from_spec  # noqa: E402
from plant_sim.physics.sensors import StrutFault, strut_part  # noqa: E402
from plant_sim.sim.closed_loop import SENSOR_SEED, closed_loop  # noqa: E402

RUN = "lqg_fx"
FAULT_ROAD = "iso8608:C:20:10:11"        # untuned road seed
DRIFT_FAULT_ROAD = "iso8608:C:20:20:11"  # drift: 16 s after the onset
ONSET_S = 4.0
DRIFT_RATES = (1.0, 0.1)                 # x the rated worst bias per s
PRESSURE_DRIFT_RATES = (10.0, 1.0)       # the pressures' (8 s bound at 1 x: the 16 s after the onset hold it)
WHY_BIT = {v.upper(): b for b, v in WHY_NAMES.items()}   # ST_SensMon name -> SENS_WHY_* bit
# the supervisor's reaction after a verdict: the rig's bounds less their RX timeout
REACTION_MS = {"status flag": rig.BOUND_DETECT_MS - rig.RX_TIMEOUT_MS,
               "strut passive": rig.BOUND_PASSIVE_MS - rig.RX_TIMEOUT_MS,
               "valve 0 V": rig.BOUND_ZERO_V_MS - rig.RX_TIMEOUT_MS}


def _params(pset: str, bias_sign: float) -> Params:
    p = load_params(pset)
    return p if bias_sign > 0 else lqg_matrix.with_bias_sign(p, bias_sign)


def monitored(pset: str, road: str, faults: tuple[StrutFault, ...] = (), bias_sign: float = 1.0) -> dict[str, Any]:
    """One drive with the monitor on it: first verdict (period, mask, reasons) and per channel the
    largest repeat run off the rail, run of readings at the rail, |bias| / rated and run beyond
    the bias limit; the largest |pA + pB - Ps| (counts) and run beyond its limit; the force F."""
    p = _params(pset, bias_sign)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # rail clips on potholes: the monitor's business here
        res = closed_loop(p, from_spec(road), RUN, sensor_seed=SENSOR_SEED, strut_faults=faults)
    tab = monitor_inputs(p, res["strut_meas"])
    fx = to_fixed(p)
    th = thresholds(p)["channels"]
    lsb_q16 = [th[c]["bias_limit_q16"] / th[c]["bias_limit"] for c in CHANNELS[:N_BIAS]]
    rated = [th[c]["bias_rated"] for c in CHANNELS[:N_BIAS]]
    mon = SensorMonitor(fx)
    first = None
    rep = [0] * len(CHANNELS)
    rail = [0] * len(CHANNELS)
    beyond = [0] * len(mon.beyond)
    bmax = [0.0] * N_BIAS
    psum_max = 0.0
    ps = thresholds(p)["pressure_sum"]
    psum_counts = ps["psum"] / ps["lsb"]
    for k, row in enumerate(tab):
        st, mask = mon.step([int(v) for v in row[:N_CH]], [int(v) for v in row[N_CH:]])
        at = [int(v) >= r or int(v) <= lo for v, r, lo in zip(row[:N_CH], fx["rail"], fx["rail_lo"])]
        rep = [a if at_i else max(a, b) for a, b, at_i in zip(rep, mon.repeats, at)]
        rail = [max(a, b + 1) if at_i else a for a, b, at_i in zip(rail, mon.repeats, at)]
        beyond = [max(a, b) for a, b in zip(beyond, mon.beyond)]
        bmax = [max(bmax[i], abs(int(row[N_CH + i])) / lsb_q16[i] / rated[i]) for i in range(N_BIAS)]
        i_a, i_b = (CHANNELS.index(c) for c in PRESSURES)
        psum_max = max(psum_max, abs(int(row[i_a]) + int(row[i_b]) - psum_counts))
        if st == SENS_FAULT and first is None:
            first = dict(k=k, mask=mask, why=list(mon.why))
            if faults:
                break                       # a fault run ends at its verdict (the rest is the safe state)
    return dict(set=pset, road=road, bias_sign=bias_sign, first=first, max_repeats=rep, max_rail=rail,
                max_beyond=beyond, max_bias_rel=bmax, max_psum_counts=psum_max, F=res["F"][:len(tab) + 1].tolist())


def _job(args: tuple) -> dict[str, Any]:
    return monitored(*args)


def clean_jobs(sets: list[str], seeds: list[int]) -> list[tuple]:
    jobs = [(s, r) for s in sets for r in rm.roads(seeds)]
    jobs += [(s, lqg_matrix.DRIFT_ROAD, (), sign) for s in sets for sign in (1.0, -1.0)]
    return jobs


def fault_cases(p: Params, channels: tuple[str, ...] = CHANNELS) -> list[tuple[str, str, StrutFault]]:
    """(kind, label, fault) of every case on one parameter set (on `channels`)."""
    out = []
    for ch in CHANNELS:
        rng = getattr(p.strut_sensors, strut_part(ch) + "_range")
        out.append(("strut_stuck", "stuck", StrutFault(ch, "stuck", ONSET_S)))
        out.append(("strut_dropout", "dropout 0", StrutFault(ch, "dropout", ONSET_S)))
        out.append(("strut_dropout", "dropout low rail", StrutFault(ch, "dropout", ONSET_S, value=-rng)))
        out.append(("strut_saturated", "saturated high", StrutFault(ch, "saturated", ONSET_S)))
        out.append(("strut_saturated", "saturated low", StrutFault(ch, "saturated", ONSET_S, value=-1.0)))
    for ch, rates in ((c, DRIFT_RATES) for c in CHANNELS[:N_BIAS]):
        rated = abs(getattr(p.strut_sensors, ch + "_bias"))
        for m in rates:
            out.append(("strut_drift", f"drift {m:g} x rated/s", StrutFault(ch, "drift", ONSET_S, rate=m * rated)))
    for ch in PRESSURES:
        rated = abs(p.strut_sensors.pressure_bias)
        for m in PRESSURE_DRIFT_RATES:
            out.append(("strut_drift", f"drift {m:g} x rated/s", StrutFault(ch, "drift", ONSET_S, rate=m * rated)))
    return [c for c in out if c[2].channel in channels]


def run_all(sets: list[str], seeds: list[int], workers: int, clean: bool, faulty: bool,
            channels: tuple[str, ...] = CHANNELS) -> dict[str, Any]:
    """{'clean': fault-free drives, 'ref': {set: the fault road without a fault}, 'faults':
    [((set, kind, label, fault), drive)]}."""
    cjobs: list[tuple] = clean_jobs(sets, seeds) if clean else []
    cases = [(s, kind, label, f) for s in sets
             for kind, label, f in (fault_cases(load_params(s), channels) if faulty else [])]
    fjobs = [(s, DRIFT_FAULT_ROAD if f.mode == "drift" else FAULT_ROAD, (f,)) for s, _, _, f in cases]
    rjobs = [(s, FAULT_ROAD) for s in sets] if faulty else []
    with ProcessPoolExecutor(max_workers=workers) as ex:
        out = list(ex.map(_job, cjobs + rjobs + fjobs))
    nc, nr = len(cjobs), len(rjobs)
    return dict(clean=out[:nc], ref={r["set"]: r for r in out[nc:nc + nr]}, faults=list(zip(cases, out[nc + nr:])))


def clean_table(rows: list[dict[str, Any]]) -> tuple[str, int]:
    lines = ["fault-free drives (lqg_fx; every drive at the rated worst biases, the 60 s ones at +- rated):"]
    trips = 0
    for s in sorted({r["set"] for r in rows}):
        rs = [r for r in rows if r["set"] == s]
        p = load_params(s)
        fx = to_fixed(p)
        tr = [r for r in rs if r["first"] is not None]
        trips += len(tr)
        lines.append(f"  {s}: {len(rs)} drives, {len(tr)} with a verdict"
                     + "".join(f"; TRIP {r['road']} bias {r['bias_sign']:+g} at {r['first']['k']} ms why {r['first']['why']}" for r in tr))
        for i, ch in enumerate(CHANNELS):
            rep = max(rs, key=lambda r: r["max_repeats"][i])
            rail = max(rs, key=lambda r: r["max_rail"][i])
            txt = (f"    {ch:<12s} longest repeat run {rep['max_repeats'][i]:3d} of {fx['stuck_repeats'][i]} ({rep['road']}); "
                   f"longest rail run {rail['max_rail'][i]:3d} of {fx['sat_repeats'][i] + 1} ({rail['road']})")
            if i < N_BIAS:
                b = max(rs, key=lambda r: r["max_bias_rel"][i])
                bb = max(rs, key=lambda r: r["max_beyond"][i])
                lim = thresholds(p)["channels"][ch]
                txt += (f"; |bias est| up to {b['max_bias_rel'][i]:.2f} x rated (limit {lim['bias_limit'] / lim['bias_rated']:.2f}; "
                        f"{b['road']} bias {b['bias_sign']:+g}), longest run beyond the limit {bb['max_beyond'][i]} of "
                        f"{fx['drift_periods']} ({bb['road']})")
            lines.append(txt)
        ps = max(rs, key=lambda r: r["max_psum_counts"])
        pb = max(rs, key=lambda r: r["max_beyond"][DRIFT_PSUM])
        lim = thresholds(p)["pressure_sum"]
        lines.append(f"    pressure sum |pA + pB - Ps| up to {ps['max_psum_counts']:.2f} counts (limit "
                     f"{lim['limit'] / lim['lsb']:.2f}; {ps['road']}), longest run beyond the limit "
                     f"{pb['max_beyond'][DRIFT_PSUM]} of {fx['drift_periods']} ({pb['road']})")
    return "\n".join(lines), trips


def fault_table(res: dict[str, Any]) -> tuple[str, int]:
    lines = [f"faults (lqg_fx, onset {ONSET_S:g} s; {FAULT_ROAD}, drift {DRIFT_FAULT_ROAD}); latency = onset to the "
             "monitor's verdict incl. its step; then the supervisor's existing reaction "
             + ", ".join(f"{k} +{v:g} ms" for k, v in REACTION_MS.items()) + ":"]
    ref = res["ref"]
    bad = 0
    for (s, kind, label, f), r in res["faults"]:
        p = load_params(s)
        bound = sf.detect_latency_ms(kind, f.channel, p, f.rate if f.mode == "drift" else None)
        k0 = int(round(ONSET_S / 1e-3))
        if r["first"] is None:
            bad += 1
            lines.append(f"  {s:<9s} {f.channel:<12s} {label:<22s} NOT DETECTED")
            continue
        lat = r["first"]["k"] - k0 + 1
        why = r["first"]["why"][CHANNELS.index(f.channel)]
        expect = WHY_BIT[sf.expected_reason(kind, {"channel": f.channel, "value": f.value}, p)]
        # a pressure sum's drift is a verdict on both pressure channels
        chans = PRESSURES if (f.mode == "drift" and f.channel in PRESSURES) else (f.channel,)
        ok = lat <= bound and (why & expect) != 0 and r["first"]["mask"] == sum(1 << CHANNELS.index(c) for c in chans)
        bad += not ok
        n = min(len(r["F"]), len(ref[s]["F"]))
        dF = float(np.max(np.abs(np.asarray(r["F"][k0:n]) - np.asarray(ref[s]["F"][k0:n])))) if n > k0 else 0.0
        names = "+".join(v for b, v in WHY_NAMES.items() if why & b)
        react = ", ".join(f"{k} {lat + v:g}" for k, v in REACTION_MS.items())
        lines.append(f"  {s:<9s} {f.channel:<12s} {label:<22s} latency {lat:6d} ms (bound {bound:7.1f}) {names:<10s} "
                     f"-> {react} ms; max |dF| before the verdict {dF:6.0f} N  {'ok' if ok else 'NOT OK'}")
    lines.append("  campaign bounds (plant_sim.hil.rig EXPECT, the largest latency over sets and channels): "
                 + "; ".join(f"{k} detect {rig.EXPECT[k]['detect_ms']:.0f} / passive {rig.EXPECT[k]['passive_ms']:.0f} / "
                             f"0 V {rig.EXPECT[k]['zero_v_ms']:.0f} ms" for k in sf.STRUT_FAULT_KINDS))
    return "\n".join(lines), bad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", nargs="+", default=param_sets(), choices=param_sets())
    ap.add_argument("--seeds", nargs="+", type=int, default=list(rm.REPORT_SEEDS))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--clean-only", action="store_true")
    ap.add_argument("--faults-only", action="store_true")
    ap.add_argument("--channels", nargs="+", default=list(CHANNELS), choices=CHANNELS, help="the fault cases' channels")
    ap.add_argument("--json", metavar="FILE", help="write every drive's figures here")
    a = ap.parse_args(argv)
    for s in a.sets:
        print(describe(load_params(s)))
    res = run_all(a.sets, a.seeds, a.workers, clean=not a.faults_only, faulty=not a.clean_only,
                  channels=tuple(a.channels))
    trips = bad = 0
    if res["clean"]:
        txt, trips = clean_table(res["clean"])
        print(txt)
    if res["faults"]:
        txt, bad = fault_table(res)
        print(txt)
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps({k: [{kk: vv for kk, vv in r.items() if kk != "F"} for r in v]
                                            for k, v in (("clean", res["clean"]), ("ref", list(res["ref"].values())),
                                                         ("faults", [dict(r, case=c) for c, r in res["faults"]]))},
                                           indent=1, default=str))
    print(f"sensor faults: {trips} verdicts on fault-free drives, {bad} fault cases not detected within their bound")
    return 1 if (trips or bad) else 0


if __name__ == "__main__":
    sys.exit(main())
