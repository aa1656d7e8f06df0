"""Write the self-made golden vectors tests/firmware/vectors/self_seed_{tdc,open_loop}.csv.

Independent float implementation of docs/control-law.md (not plant_sim.control.golden), on a frozen
configuration (self_seed.json, the design's seed config at the time of writing, with the
integrating-actuator law phi_hat = 1 and no piston lead, piston_lead = 0, of that time), so these vectors stay valid when the design is
retuned and keep the phi_hat = 1 end of the law covered while the design sets use phi_hat < 1. Inputs: synthetic chassis/wheel signals (sines,
a bump that saturates the LQR reference, a step), quantised to the DBC scales; the force is a
first-order actuator F(k+1) = phi F + gamma u_a - c' dvrel with measurement noise, closed around
the reference controller. 2 s at 1 kHz.
    python tests/firmware/make_self_vector.py
"""
import json
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent / "vectors"
SCALE = (1e-5, 1e-4, 1e-6, 2e-4)


def sat(v, lim):
    return max(-lim, min(lim, v))


class Ref:
    def __init__(self, c):
        self.c = c
        self.started = False

    def step(self, x, F):
        c = self.c
        T = c["T_s"]
        vrel = x[1] - x[3]
        if not self.started:
            self.xm, self.ua, self.Fp, self.vp, self.started = F, 0.0, F, vrel, True
        r = sat(-sum(k * xi for k, xi in zip(c["K"], x)), c["force_limit_N"])
        dxm = T / c["tau_m_s"] * (r - self.xm)
        e = self.xm - F
        if c["mode"] == "tdc":
            u = self.ua + c["tdc_gain_V_per_N"] * (-c["phi_hat"] * (F - self.Fp) + dxm + T / c["tau_e_s"] * e
                                                   + c["piston_comp_N_per_mps"] * (vrel - self.vp))
        else:
            u = c["open_loop_gain_V_per_N"] * r + c["open_loop_piston_V_per_mps"] * vrel
        ua = sat(u, c["v_max_V"])
        self.xm += dxm
        self.Fp, self.vp, self.ua = F, vrel, ua
        return r, ua


def inputs(n, T, rng):
    t = np.arange(n) * T
    x1 = 0.004 * np.sin(2 * math.pi * 1.3 * t) + 0.002 * np.sin(2 * math.pi * 9.0 * t)
    x1 += np.where((t > 0.8) & (t < 1.0), 0.06 * np.sin(math.pi * (t - 0.8) / 0.2), 0.0)   # bump
    x1 += np.where(t > 1.5, -0.01, 0.0)                                                    # step
    x2 = 0.15 * np.cos(2 * math.pi * 1.3 * t) + rng.normal(0, 1e-3, n)
    x3 = 0.0004 * np.sin(2 * math.pi * 11.0 * t) + rng.normal(0, 2e-6, n)
    x4 = 0.3 * np.cos(2 * math.pi * 11.0 * t) + rng.normal(0, 2e-3, n)
    X = np.stack([x1, x2, x3, x4], 1)
    return np.round(X / SCALE) * SCALE    # what the bus carries


def write(cfg, mode, n=2000):
    c = dict(cfg, mode=mode)
    rng = np.random.default_rng(3)
    X = inputs(n, c["T_s"], rng)
    d = c["design"]
    phi, gamma = d["phi_nom"], d["gamma_nom_N_per_V"]
    cprime = d["c_N_per_m"] / d["a_per_s"] * (1 - phi)
    ref = Ref(c)
    F, vprev = 0.0, X[0, 1] - X[0, 3]
    rows = []
    for k in range(n):
        Fm = float(np.round(F + rng.normal(0, 2.0)))
        r, u = ref.step(X[k], Fm)
        rows.append((k, *X[k], Fm, r, u))
        vrel = X[k, 1] - X[k, 3]
        F = phi * F + gamma * u - cprime * vrel
        vprev = vrel
    p = HERE / f"self_seed_{mode}.csv"
    with p.open("w") as f:
        f.write(f"# params=@self_seed.json mode={mode}\n")
        f.write("k,x1,x2,x3,x4,F,r,u\n")
        for row in rows:
            f.write("%d,%.6g,%.6g,%.6g,%.6g,%.0f,%.9g,%.9g\n" % row)
    sat_u = sum(abs(r[-1]) >= c["v_max_V"] for r in rows)
    sat_r = sum(abs(r[-2]) >= c["force_limit_N"] - 1e-9 for r in rows)
    print(f"{p}: {n} rows, {sat_r} with r at the limit, {sat_u} with u at the limit")


def main():
    cfg = json.loads((HERE / "self_seed.json").read_text())
    for mode in ("tdc", "open_loop"):
        write(cfg, mode)


if __name__ == "__main__":
    main()
