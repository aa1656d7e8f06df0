"""`make bench-all` (and `make bench`): the performance figures as ratios, measured one after the
other in one run by the owners' own benchmark scripts (nothing is re-measured here), each with its
verdict against bench_targets.toml (the HIL figures against hil_bench.py's own targets):

  plant         scripts/bench_plant.py         full nonlinear plant vs naive solve_ivp, CPU time of
                                               a 10 s drive; real-time factor
  firmware      scripts/bench_step.sh          instructions per control step (callgrind), fixed
                                               point vs double precision
  HIL           make hil-bench                 lockstep sim-time / wall-time (microVM or native vcan)
  evaluation    build/report/results.json      runtime of the last full `make report` (no target)
  eval workers  scripts/bench_eval_workers.py  sweep throughput, 2 Dask workers vs 1

A script that is missing or fails is printed as such with its reason, never replaced by a number.

    python -m plant_sim.evaluation.bench [--skip-hil] [--hil-timeout 1200]
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from plant_sim import console
from plant_sim.datafile import load_toml
from plant_sim.paths import ROOT
PY = sys.executable


def _run(cmd: Sequence[str], timeout: float) -> tuple[str | None, str | None, float]:
    """(output, error, wall). The command runs in its own process group, which is ended as a whole
    on timeout (a microVM holds the pipes otherwise); on any failure the error carries the output
    so far (the HIL script prints each part as soon as it is measured)."""
    t0 = time.perf_counter()
    with subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          start_new_session=True) as pr:
        try:
            out, _ = pr.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(pr.pid, signal.SIGTERM)
            try:
                out, _ = pr.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(pr.pid, signal.SIGKILL)
                out, _ = pr.communicate()
            return None, f"timed out after {timeout:g} s\n{out}", time.perf_counter() - t0
    if pr.returncode != 0:
        return None, f"exit {pr.returncode}:\n{out}", time.perf_counter() - t0
    return out, None, time.perf_counter() - t0


def _short(err: str) -> str:
    first = err.splitlines()[0] if err else ""
    tail = [ln for ln in err.splitlines()[1:] if ln.strip()][-3:]
    return first + (": " + " | ".join(tail) if tail else "")


def _script(name: str, runner: str, timeout: float) -> dict[str, Any]:
    """dict(status, wall_s, output) of one owner's script in scripts/ (missing / failed with the
    reason otherwise)."""
    script = ROOT / "scripts" / name
    if not script.exists():
        return dict(status="missing", reason=f"{script.relative_to(ROOT)} not found")
    out, err, wall = _run([runner, str(script)], timeout)
    if err:
        return dict(status="failed", reason=_short(err))
    return dict(status="ok", wall_s=wall, output=out)


def plant(timeout: float = 900) -> dict[str, Any]:
    d = _script("bench_plant.py", PY, timeout)
    if d["status"] != "ok":
        return d
    out = d["output"]
    m = re.search(r"hydraulic.*?([\d.]+) s CPU\s+real-time factor\s+([\d.]+)x", out)
    if m:
        d["plant_cpu_s"], d["real_time_factor"] = float(m.group(1)), float(m.group(2))
    m = re.search(r"solve_ivp.*?([\d.]+) s CPU", out)
    if m:
        d["baseline_cpu_s"] = float(m.group(1))
    m = re.search(r"speed-up over the baseline:\s*([\d.]+)x", out)
    if m:
        d["speedup"] = float(m.group(1))
    return d


def step(timeout: float = 900) -> dict[str, Any]:
    d = _script("bench_step.sh", "bash", timeout)
    if d["status"] != "ok":
        return d
    out = d["output"]
    for key, label in (("fixed", "fixed-point core"), ("double", "double precision")):
        m = re.search(label + r"\s*:\s*(\d+) steps: mean ([\d.]+), max (\d+)", out)
        if m:
            d[f"{key}_steps"], d[f"{key}_mean"], d[f"{key}_max"] = int(m.group(1)), float(m.group(2)), int(m.group(3))
    return d


def hil(timeout: float = 1200) -> dict[str, Any]:
    if not (ROOT / "scripts" / "hil_bench.py").exists():
        return dict(status="missing", reason="scripts/hil_bench.py not found")
    bench_json = ROOT / "build" / "hil" / "bench.json"
    before = bench_json.stat().st_mtime if bench_json.exists() else 0.0
    out, err, wall = _run(["make", "--no-print-directory", "hil-bench"], timeout)
    if err or not bench_json.exists() or bench_json.stat().st_mtime <= before:
        # the script prints each part as JSON as soon as it is measured: keep what it did measure
        j = _printed_json(out or err or "")
        if "lockstep" not in j:
            return dict(status="failed", reason=_short(err) if err else
                        "make hil-bench did not write build/hil/bench.json")
        j["note"] = ("make hil-bench did not complete after its lockstep part (" +
                     (_short(err) if err else "no bench.json") + "); lockstep figures as it printed them")
    else:
        j = json.loads(bench_json.read_text())
    d = dict(status="ok", wall_s=wall, in_vm=j.get("in_vm", "HIL_IN_VM" in (out or err or "") or None),
             note=j.get("note"), **{f"lockstep_{k}": v for k, v in j.get("lockstep", {}).items()})
    rt = j.get("realtime")
    if rt:
        d.update({f"realtime_{k}": v for k, v in rt.items()})
    return d


def _printed_json(text: str) -> dict[str, Any]:
    """{"lockstep": {...}, "realtime": {...}} from the JSON blocks scripts/hil_bench.py prints."""
    found: dict[str, Any] = {}
    for m in re.finditer(r'^\{\n  "(lockstep|realtime)": \{.*?^\}', text, flags=re.M | re.S):
        try:
            found.update(json.loads(m.group(0)))
        except ValueError:
            pass
    return found


def workers(timeout: float = 1800) -> dict[str, Any]:
    d = _script("bench_eval_workers.py", PY, timeout)
    if d["status"] != "ok":
        return d
    out = d["output"]
    for w in (1, 2):
        m = re.search(rf"{w} worker\(s\): median ([\d.]+) cases/s", out)
        if m:
            d[f"w{w}_cases_per_s"] = float(m.group(1))
    m = re.search(r"load average \(1/5/15 min\) before ([\d.]+)/.*after ([\d.]+)/", out)
    if m:
        d["load_before"], d["load_after"] = float(m.group(1)), float(m.group(2))
    return d


def evaluation() -> dict[str, Any]:
    p = ROOT / "build" / "report" / "results.json"
    if not p.exists():
        return dict(status="missing", reason="no build/report/results.json (run make report)")
    j = json.loads(p.read_text())
    return dict(status="ok", form=j.get("form"), runtime_s=j.get("runtime_s"),
                cases=j.get("options", {}).get("cases"), sets=j.get("options", {}).get("sets"))


TARGETS_FILE = Path(__file__).with_name("bench_targets.toml")


class BenchError(ValueError):
    """The benchmark targets file is missing a key or has a bad value (named)."""


@dataclass(frozen=True)
class Targets:
    plant_rtf_min: float
    step_mean_max: float
    workers_speedup_min: float


def load_targets(path: Path = TARGETS_FILE) -> Targets:
    return load_toml(path, lambda d: Targets(float(d["plant"]["real_time_factor_min"]),
                                             float(d["step"]["fixed_mean_instructions_max"]),
                                             float(d["workers"]["speedup_min"])), BenchError)


def _num(v: float | None, spec: str) -> str:
    """A measured figure, or '-' when the script did not report it."""
    return "-" if v is None else format(v, spec)


def _verdict(met: bool | None) -> str:
    return "-" if met is None else ("met" if met else "NOT met")


@dataclass(frozen=True)
class Row:
    figure: str
    measured: str = ""
    baseline: str = ""
    ratio: str = ""
    target: str = ""
    met: bool | None = None      # None: a figure without a target
    failure: str = ""            # the script's status and reason when it gave no figure

    def line(self) -> str:
        if self.failure:
            return f"{self.figure:<40s} {self.failure}"
        return (f"{self.figure:<40s} {self.measured:>22s} {self.baseline:>22s} {self.ratio:>9s}  "
                f"{_verdict(self.met):<8s} {self.target}")


def _failed(figure: str, d: Mapping[str, Any], what: str = "unparsed output") -> Row:
    return Row(figure, failure=f"{d['status'].upper()}: {d.get('reason', what)}")


def _rows(res: Mapping[str, Mapping[str, Any]], tg: Targets) -> list[Row]:
    rows = []
    p = res["plant"]
    if p["status"] == "ok" and "speedup" in p:
        rows.append(Row("plant: 10 s drive, CPU", f"{p['plant_cpu_s']:.3f} s",
                        f"{p.get('baseline_cpu_s', float('nan')):.3f} s", f"{p['speedup']:.0f}x",
                        f"plant {p['real_time_factor']:.0f}x real time (>= {tg.plant_rtf_min:g}x)",
                        p["real_time_factor"] >= tg.plant_rtf_min))
    else:
        rows.append(_failed("plant vs naive solver", p))
    s = res["step"]
    if s["status"] == "ok" and "fixed_mean" in s and "double_mean" in s:
        rows.append(Row("control step, instructions mean", f"{s['fixed_mean']:.0f}", f"{s['double_mean']:.0f}",
                        f"{s['fixed_mean'] / s['double_mean']:.2f}x",
                        f"fixed <= {tg.step_mean_max:g} (max {s['fixed_max']}, double max {s['double_max']})",
                        s["fixed_mean"] <= tg.step_mean_max))
    else:
        raw = [ln for ln in s.get("output", "").splitlines() if "instructions" in ln or "steps" in ln]
        rows.append(_failed("fixed vs double step", s, "output not understood: " + " | ".join(raw[:2])))
    h = res["hil"]
    if h["status"] == "ok" and h.get("lockstep_sim_s"):
        where = "TCG microVM" if (h.get("in_vm") or "TCG" in str(h.get("lockstep_target"))) else "native vcan"
        rows.append(Row("HIL lockstep sim-time/wall-time", f"{h['lockstep_sim_s']:.1f} s",
                        f"{h['lockstep_wall_s']:.1f} s", f"{h['lockstep_sim_s'] / h['lockstep_wall_s']:.2f}x",
                        f"{where}: {h.get('lockstep_target')}", h.get("lockstep_met")))
        if "realtime_ecu_missed_deadlines" in h:
            rows.append(Row("HIL real time", f"{h['realtime_ecu_missed_deadlines']} missed",
                            f"p99 {_num(h.get('realtime_sensor_to_cmd_us_p99'), '.0f')} us", "",
                            f"{where}, {h.get('realtime_duration_s')} s: {h.get('realtime_targets')}",
                            h.get("realtime_met")))
        if h.get("note"):
            rows.append(Row("", failure=f"note: {h['note']}"))
    else:
        rows.append(_failed("HIL sim-time/wall-time", h, "no lockstep figures"))
    w = res["workers"]
    if w["status"] == "ok" and "w1_cases_per_s" in w and "w2_cases_per_s" in w:
        ratio = w["w2_cases_per_s"] / w["w1_cases_per_s"]
        rows.append(Row("eval sweep cases/s, 2 vs 1 workers", f"{w['w2_cases_per_s']:.3f}",
                        f"{w['w1_cases_per_s']:.3f}", f"{ratio:.2f}x",
                        f">= {tg.workers_speedup_min:g}x (load {_num(w.get('load_before'), '.1f')} -> "
                        f"{_num(w.get('load_after'), '.1f')})", ratio >= tg.workers_speedup_min))
    else:
        rows.append(_failed("eval workers", w))
    e = res["evaluation"]
    if e["status"] == "ok":
        rows.append(Row("evaluation, last make report", f"{e['runtime_s']:.0f} s", "", "",
                        f"no target: the run time the docs quote ({e['form']} form, {e['cases']} cases x "
                        f"{len(e['sets'] or [])} sets)"))
    else:
        rows.append(_failed("evaluation", e))
    return rows


def table(res: Mapping[str, Mapping[str, Any]], targets: Targets | None = None) -> str:
    rows = _rows(res, targets or load_targets())
    head = (f"{'figure':<40s} {'measured':>22s} {'baseline':>22s} {'ratio':>9s}  {'verdict':<8s} target")
    return "\n".join(["", "make bench: the performance figures, measured one after the other in this run",
                      head] + [r.line() for r in rows])


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim bench", description=__doc__.split("\n")[0])
    ap.add_argument("--skip-hil", action="store_true")
    ap.add_argument("--hil-timeout", type=float, default=900)
    ap.add_argument("--out", default=str(ROOT / "build" / "bench" / "bench.json"))
    a = ap.parse_args(argv)
    res: dict[str, dict[str, Any]] = {}
    for name, fn in (("plant", plant), ("step", step), ("workers", workers)):
        sys.stderr.write(f"bench: {name} ...\n")
        res[name] = fn()
    if a.skip_hil:
        res["hil"] = dict(status="skipped", reason="--skip-hil")
    else:
        sys.stderr.write("bench: hil (make hil-bench) ...\n")
        res["hil"] = hil(a.hil_timeout)
    res["evaluation"] = evaluation()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({k: {kk: vv for kk, vv in v.items() if kk != "output"} for k, v in res.items()},
                              indent=2) + "\n")
    for name in ("plant", "step", "workers"):
        if res[name].get("output"):
            print(f"---- {name}\n{res[name]['output'].rstrip()}")
    print(table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
