"""Golden-vector test driver (`make test-vectors`).

For every vector (tests/vectors/*.csv from the design, tests/firmware/vectors/*.csv self-made),
read `# params=<set> mode=<tdc|open_loop>` from the first line, build the float controller config
(plant_sim.control.design.controller_config, or a committed JSON config when params=@path), write its
fixed-point header with plant_sim.control.header, compile tests/firmware/vector_check.c against it and
replay the vector. Fails when any vector exceeds the tolerance or when no vector exists.
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from plant_sim.control.header import X_SCALE, write_header  # noqa: E402

WARN = ["-std=c11", "-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion", "-Wshadow", "-Werror"]


def header_line(path: Path) -> tuple[str, str, bool]:
    """(params, mode, scheduler on) of `# params=<set> mode=<tdc|open_loop> [sched=on|off]`."""
    first = path.open().readline()
    m = re.match(r"#\s*params=(\S+)\s+mode=(tdc|open_loop)(?:\s+sched=(on|off))?", first)
    if not m:
        raise SystemExit(f"{path}: first line must be '# params=<set> mode=<tdc|open_loop>', got {first!r}")
    return m.group(1), m.group(2), m.group(3) != "off"


def config_for(params: str, mode: str, vector: Path, sched: bool = True) -> dict:
    if params.startswith("@"):
        cfg = json.loads((vector.parent / params[1:]).read_text())
        cfg["mode"] = mode
        return cfg
    from plant_sim.control.design import controller_config
    cfg = controller_config(params, mode=mode)
    return cfg if sched else dict(cfg, sched_enabled=False)


def end_to_end(runner: Path, cfg: dict, vector: Path) -> bool:
    """The vector's sensor readings as frames -> ecu_receive/ecu_step: the core's estimate equals
    the vector's x_hat and F bit for bit on every step (the estimator runs from the first frame),
    and the decoded ECU_ValveCmd matches the float golden model (plant_sim.control.golden)
    started at the step the supervisor turned ACTIVE (after qualification), within the tolerances
    of the control-law check, on the bus values (N and mV integers). A law-only vector (no
    readings, tests/firmware/vectors) has no end-to-end run: said so, and not counted as one."""
    import numpy as np
    from plant_sim.control.golden import GoldenController
    out = subprocess.run([str(runner), str(vector)], capture_output=True, text=True)
    if out.returncode == 3:
        print(f"{vector.relative_to(ROOT)}: law-only vector (no sensor readings): no end-to-end run")
        return True
    if out.returncode != 0:
        print(f"{vector.relative_to(ROOT)}: end-to-end run failed: {out.stderr.strip()}")
        return False
    ecu = np.loadtxt(out.stdout.splitlines(), delimiter=",", ndmin=2)
    data = np.loadtxt(vector, delimiter=",", comments="#", skiprows=2, ndmin=2)
    want = np.column_stack([np.rint(data[:, 1:5] / np.array(X_SCALE)), data[:, 5]])
    est_bad = np.flatnonzero(np.any(ecu[:, 4:9] != want, axis=1))
    if est_bad.size:
        k = int(est_bad[0])
        print(f"{vector.relative_to(ROOT)}: end-to-end: the core's estimate differs from the vector's at "
              f"k={k}: {ecu[k, 4:9].astype(int).tolist()} != {want[k].astype(int).tolist()} ({est_bad.size} rows)")
        return False
    active = np.flatnonzero(ecu[:, 1] == 1)
    if active.size == 0 or np.any(ecu[active[0]:, 1] != 1):
        print(f"{vector.relative_to(ROOT)}: end-to-end: not continuously ACTIVE after qualification")
        return False
    k0 = int(active[0])
    g = GoldenController(cfg)
    ref = np.array([g.step(row[1:5], row[5]) for row in data[k0:]])
    dr = np.abs(ecu[k0:, 2] - np.round(ref[:, 0])).max()
    du = np.abs(ecu[k0:, 3] / 1000.0 - ref[:, 1]).max()
    tol_r = 1e-3 * cfg["force_limit_N"] + 1.0           # + 1 N: CMD_ForceRef is an integer
    tol_u = 1e-3 + 1e-3 * cfg["v_max_V"]
    ok = dr <= tol_r and du <= tol_u
    print(f"{vector.relative_to(ROOT)}: end-to-end via sensor frames: estimate bit-identical on {len(ecu)} steps; "
          f"ACTIVE from k={k0}: max |dForceRef| = {dr:.0f} N (tol {tol_r:.1f}), max |dVoltage| = {du * 1e3:.2f} mV "
          f"(tol {tol_u * 1e3:.1f}): {'PASS' if ok else 'FAIL'}")
    return ok


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True)
    ap.add_argument("--cc", default="gcc")
    a = ap.parse_args()
    build = Path(a.build)
    vectors = sorted((ROOT / "tests/vectors").glob("*.csv")) + sorted((ROOT / "tests/firmware/vectors").glob("*.csv"))
    if not vectors:
        print("test-vectors: no vectors found")
        return 1
    srcs = [str(p) for p in sorted((ROOT / "firmware/core").glob("*.c")) + sorted((ROOT / "firmware/generated").glob("*.c"))]
    built: dict[tuple[str, str], Path] = {}
    runners: dict[tuple[str, str], Path] = {}
    configs: dict[tuple[str, str], dict] = {}
    failed = 0
    for v in vectors:
        params, mode, sched = header_line(v)
        key = (params, mode, sched)
        if key not in built:
            tag = re.sub(r"[^A-Za-z0-9_]", "_", f"{params}_{mode}{'' if sched else '_nosched'}")
            d = build / tag
            d.mkdir(parents=True, exist_ok=True)
            configs[key] = config_for(params, mode, v, sched)
            write_header(configs[key], d / "ctl_config.h")
            for name, table in (("vector_check", built), ("frame_runner", runners)):
                exe = d / name
                cmd = [a.cc, *WARN, "-O2", f"-I{d}", f"-I{ROOT}/firmware/core", f"-I{ROOT}/firmware/generated",
                       "-o", str(exe), str(ROOT / f"tests/firmware/{name}.c"), *srcs, "-lm"]
                subprocess.run(cmd, check=True)
                table[key] = exe
        r = subprocess.run([str(built[key]), str(v.relative_to(ROOT))], cwd=ROOT)
        failed += r.returncode != 0
        failed += not end_to_end(runners[key], configs[key], v)
    # the comparison must be able to fail: the first vector with one u perturbed by 12 mV
    v = vectors[0]
    lines = v.read_text().splitlines(keepends=True)
    cols = lines[10].rstrip("\n").split(",")
    cols[7] = repr(float(cols[7]) + 0.012)
    lines[10] = ",".join(cols) + "\n"
    bad = build / "perturbed.csv"
    bad.write_text("".join(lines))
    r = subprocess.run([str(built[header_line(v)]), str(bad)], capture_output=True, text=True)
    if r.returncode == 0:
        print("test-vectors: FAILED, a vector perturbed by 12 mV passed")
        failed += 1
    else:
        print("test-vectors: a vector perturbed by 12 mV is rejected (as it must be)")
    print(f"test-vectors: {len(vectors) - failed}/{len(vectors)} vectors within tolerance")
    est_failed = est_vectors(build, a.cc)
    sens_failed = sens_vectors(build, a.cc)
    return 1 if (failed or est_failed or sens_failed) else 0


def _vector_set(path: Path) -> str:
    return path.open().readline().split()[1].split("=", 1)[1]


def bit_exact_vectors(build: Path, cc: str, what: str, subdir: str, core: str, write_header, header: str,
                      perturb) -> int:
    """One core module's vectors (tests/vectors/<subdir>): the C module against the bit-exact golden
    model's outputs, per parameter set with its generated header (the module alone: <core>.c and
    tests/firmware/<core>_vector_check.c). The comparison must be able to fail: the first vector
    perturbed by `perturb(lines)` (one output changed) must be rejected. Returns the failures."""
    from plant_sim.physics.params import load_params
    vectors = sorted((ROOT / "tests/vectors" / subdir).glob("*.csv"))
    if not vectors:
        print(f"test-vectors: no {what} vectors found")
        return 1
    exes: dict[str, Path] = {}
    failed = 0
    for v in vectors:
        pset = _vector_set(v)
        if pset not in exes:
            d = build / f"{subdir}_{pset}"
            d.mkdir(parents=True, exist_ok=True)
            write_header(load_params(pset), d / header)
            exe = d / f"{core}_vector_check"
            subprocess.run([cc, *WARN, "-O2", f"-I{d}", f"-I{ROOT}/firmware/core", f"-I{ROOT}/firmware/generated",
                            "-o", str(exe), str(ROOT / f"tests/firmware/{core}_vector_check.c"),
                            str(ROOT / f"firmware/core/{core}.c")], check=True)
            exes[pset] = exe
        failed += subprocess.run([str(exes[pset]), str(v.relative_to(ROOT))], cwd=ROOT).returncode != 0
    v, why = perturb(vectors)
    lines = v.read_text().splitlines(keepends=True)
    bad = build / f"{subdir}_perturbed.csv"
    bad.write_text("".join(why(lines)))
    if subprocess.run([str(exes[_vector_set(v)]), str(bad)], capture_output=True).returncode == 0:
        print(f"test-vectors: FAILED, one {what} vector with {why.__doc__} passed")
        failed += 1
    else:
        print(f"test-vectors: one {what} vector with {why.__doc__} is rejected (as it must be)")
    print(f"test-vectors: {what} {len(vectors) - failed}/{len(vectors)} vectors bit-identical (C == golden)")
    return failed


def _bump_cell(lines: list[str], row: int, col: int, f) -> list[str]:
    cols = lines[row].rstrip("\n").split(",")
    cols[col] = str(f(int(cols[col])))
    return lines[:row] + [",".join(cols) + "\n"] + lines[row + 1:]


def est_vectors(build: Path, cc: str) -> int:
    """The estimator's vectors (tests/vectors/est): est_step bit for bit, with est_config.h."""
    from plant_sim.control.est_header import write_header as write_est_header

    def off_by_one(lines: list[str]) -> list[str]:
        """one posterior value off by one LSB"""
        return _bump_cell(lines, 10, -1, lambda x: x + 1)
    return bit_exact_vectors(build, cc, "estimator", "est", "est", write_est_header, "est_config.h",
                             lambda vs: (vs[0], off_by_one))


def sens_vectors(build: Path, cc: str) -> int:
    """The sensor monitor's vectors (tests/vectors/sens): sens_step bit for bit, with sens_config.h."""
    from plant_sim.control.sens_monitor import write_header as write_sens_header

    def flipped(lines: list[str]) -> list[str]:
        """one reason bit flipped"""
        return _bump_cell(lines, len(lines) - 1, -3, lambda x: x ^ 1)
    return bit_exact_vectors(build, cc, "sensor monitor", "sens", "sens", write_sens_header, "sens_config.h",
                             lambda vs: (next(p for p in vs if "stuck" in p.name), flipped))

if __name__ == "__main__":
    sys.exit(main())
