"""State estimator of the estimated-state controller: a steady-state Kalman
filter on the discrete quarter car (the LQR's model, plant_sim.physics.quarter_car.linear_model)
with the measured actuator force as a known input.

Measurements y = [zs'', zu'', x1] from the strut's sensors (plant_sim.physics.sensors.StrutSensors);
the force F (from the chamber pressures) is the known input. Each sensor's first-order low-pass
(pole p = exp(-2 pi f T), f its bandwidth in params.strut_sensors) is inverted before the update,
y~(k) = (y(k) - p y(k-1)) / (1 - p): the reading is the filter's state, so the inversion is exact
up to the LSB (whose error it amplifies, in R); uninverted, the 70 Hz body accelerometer's lag
cost ~10 points of the acceleration reduction (seed A 10 m/s: 87 -> 97 % of the full-state one). Filter state
    z = [x1, x2, x3, x4, b_s, b_u, f0, w]
x the LQR's state, b_s / b_u the body / wheel accelerometer biases (random walks: a constant bias
is estimated, so the velocities do not drift with it), f0 a constant strut-force offset (random
walk: the pressure transducers' bias and the height sensor's, ks x its offset, appear as one; without
it their static mismatch has no consistent explanation at rest and the common velocity of the two
masses, seen only through the stiff tyre, creeps off), w = zr' of the last period (the road
velocity, white: it drives x and appears in zu'' through the tyre damping bt, so it is a state
instead of a correlated noise). Per period k (current-estimator form: x_hat(k) uses y(k)):
    predict  z-(k) = Phi z+(k-1) + Gam F(k-1) + E d(z+(k-1))
    update   z+(k) = z-(k) + M (y(k) - C z-(k) - D F(k) - H d(z-(k)))
d(z) = max(0, kt x3 + bt (x4 - w) - F0): the part of the linear tyre force the lifted tyre does not
carry (E, H its effect on the state and on zu''), when `lift_off` is on (tuning/estimator.toml).
M is the steady-state gain of the linear (tyre on the road) model from the DARE.

`estimator_design(params)` returns the matrices (a dict of floats, the contract a fixed-point
port mirrors); `Estimator(design)` runs it.

CLI (the design numbers of docs/estimator.md, the fixed-point scaling check included):
    python -m plant_sim.control.estimator --params seed [--bits 16 20 24 30]
"""
from __future__ import annotations

import math
import sys
import tomllib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

from plant_sim import console
from plant_sim.paths import TUNING_DIR
from plant_sim.physics.params import Params, load_params
from plant_sim.physics.quarter_car import linear_model, static_tyre_load
from plant_sim.physics.roads import ISO8608_GD_N0, ISO8608_N0
from plant_sim.physics.sensors import (delagged_noise_sd, measured_noise_sd, state_counts,
                                       strut_channels)

ESTIMATOR_FILE = TUNING_DIR / "estimator.toml"
STATES = ("x1", "x2", "x3", "x4", "b_s", "b_u", "f0", "w")
N_X = 4          # the LQR's state
N_Z = len(STATES)


class EstimatorError(ValueError):
    """estimator.toml is unusable, or the design has no stabilising steady-state gain."""


def load_estimator(path: str | Path = ESTIMATOR_FILE) -> dict:
    """estimator.toml as {road_class, speed_mps, body_bias_walk, wheel_bias_walk,
    force_offset_walk, lift_off}."""
    d = tomllib.loads(Path(path).read_text())
    try:
        pr, mo = d["process"], d["model"]
        out = {"road_class": pr["road_class"], "speed_mps": pr["speed_mps"],
               "body_bias_walk": pr["body_bias_walk"], "wheel_bias_walk": pr["wheel_bias_walk"],
               "force_offset_walk": pr["force_offset_walk"],
               "lift_off": mo["lift_off"]}
    except KeyError as e:
        raise EstimatorError(f"{path}: missing key {e.args[0]!r}") from None
    if out["road_class"] not in ISO8608_GD_N0:
        raise EstimatorError(f"{path}: [process].road_class {out['road_class']!r} is not one of "
                             f"{', '.join(ISO8608_GD_N0)}")
    for k in ("speed_mps", "body_bias_walk", "wheel_bias_walk", "force_offset_walk"):
        v = out[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise EstimatorError(f"{path}: [process].{k} must be a number > 0, got {v!r}")
        out[k] = float(v)
    if not isinstance(out["lift_off"], bool):
        raise EstimatorError(f"{path}: [model].lift_off must be true/false, got {out['lift_off']!r}")
    return out


def road_velocity_psd(road_class: str, speed: float) -> float:
    """One-sided PSD of zr' (m^2/s^2 per Hz), flat for ISO 8608's waviness 2: (2 pi n0)^2 Gd(n0) v."""
    return (2.0 * math.pi * ISO8608_N0) ** 2 * ISO8608_GD_N0[road_class] * speed


def _zoh(A: np.ndarray, Bm: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = A.shape[0], Bm.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = A, Bm
    e = sla.expm(big * T)
    return e[:n, :n], e[:n, n:]


def estimator_design(params: Params, T: float = 1e-3, path: str | Path = ESTIMATOR_FILE) -> dict:
    """Phi, Gam, E, C, D, H, M (lists of floats) and the noise model they came from."""
    cfg = load_estimator(path)
    v = params.vehicle
    A, B, L = (np.asarray(m, float) for m in linear_model(v))
    E = np.array([0.0, 0.0, 0.0, 1.0 / v.mu])            # lifted tyre: its missing pull on mu
    Ad, ins = _zoh(A, np.column_stack([B, L, E]), T)
    Phi = np.zeros((N_Z, N_Z))
    Phi[:N_X, :N_X] = Ad
    Phi[4, 4] = Phi[5, 5] = Phi[6, 6] = 1.0              # biases, force offset: random walks
    Phi[:N_X, 6] = ins[:, 0]                             # f0 acts as the actuator force does
    Gam = np.zeros(N_Z)
    Gam[:N_X] = ins[:, 0]
    Ed = np.zeros(N_Z)
    Ed[:N_X] = ins[:, 2]
    # noise inputs: road velocity over the period (into x through Ld and into w), the two bias
    # walks, the force's error over the period (the measured F(k) held instead of the true force)
    chans = {c.name: c for c in strut_channels(params, T)}
    sd_f = params.actuator.Ap * math.sqrt(2.0) * measured_noise_sd(chans["pressure_a"])
    G = np.zeros((N_Z, 5))
    G[:N_X, 0], G[7, 0] = ins[:, 1], 1.0
    G[4, 1] = G[5, 2] = G[6, 3] = 1.0
    G[:N_X, 4] = ins[:, 0]
    q_road = road_velocity_psd(cfg["road_class"], cfg["speed_mps"]) / (2.0 * T)
    Q = np.diag([q_road, cfg["body_bias_walk"] ** 2 * T, cfg["wheel_bias_walk"] ** 2 * T,
                 cfg["force_offset_walk"] ** 2 * T, sd_f ** 2])
    C = np.zeros((3, N_Z))
    C[0, :N_X], C[0, 4], C[0, 6] = A[1], 1.0, B[1]
    C[1, :N_X], C[1, 5], C[1, 6], C[1, 7] = A[3], 1.0, B[3], L[3]
    C[2, 0] = 1.0
    D = np.array([B[1], B[3], 0.0])
    H = np.array([0.0, 1.0 / v.mu, 0.0])
    lag = [chans[name].pole for name in ("body_accel", "wheel_accel", "height")]
    sd_y = np.array([math.hypot(delagged_noise_sd(chans["body_accel"]), sd_f * B[1]),
                     math.hypot(delagged_noise_sd(chans["wheel_accel"]), sd_f * B[3]),
                     delagged_noise_sd(chans["height"])])
    R = np.diag(sd_y ** 2)
    try:
        P = sla.solve_discrete_are(Phi.T, C.T, G @ Q @ G.T, R)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise EstimatorError(f"no steady-state Kalman gain for {params.name}: {e}") from None
    S = C @ P @ C.T + R
    M = P @ C.T @ np.linalg.inv(S)
    err = (np.eye(N_Z) - M @ C) @ Phi                      # a-posteriori error dynamics
    rho = float(max(abs(np.linalg.eigvals(err))))
    if not rho < 1.0:
        raise EstimatorError(f"estimator not stable for {params.name}: spectral radius {rho:.6f}")
    P_post = (np.eye(N_Z) - M @ C) @ P
    return {"T_s": T, "Phi": Phi.tolist(), "Gam": Gam.tolist(), "E": Ed.tolist(), "C": C.tolist(),
            "D": D.tolist(), "H": H.tolist(), "M": M.tolist(), "lag_poles": lag,
            "kt": v.kt, "bt": v.bt, "F0": static_tyre_load(v), "lift_off": cfg["lift_off"],
            "sd_y": sd_y.tolist(), "sd_force": sd_f, "q_road": q_road,
            "spectral_radius": rho, "sd_post": np.sqrt(np.diag(P_post)).tolist(), "design": cfg}


class Estimator:
    """Runs estimator_design(): `update(y, F) -> z+` each period (y = [zs'', zu'', x1], F the
    measured force), then `predict(F)` with the force held over the next period."""

    def __init__(self, design: dict) -> None:
        self.Phi = np.asarray(design["Phi"], float)
        self.Gam = np.asarray(design["Gam"], float)
        self.E = np.asarray(design["E"], float)
        self.C = np.asarray(design["C"], float)
        self.D = np.asarray(design["D"], float)
        self.H = np.asarray(design["H"], float)
        self.M = np.asarray(design["M"], float)
        self.kt, self.bt, self.F0 = float(design["kt"]), float(design["bt"]), float(design["F0"])
        self.lift_off = bool(design["lift_off"])
        self.lag = np.asarray(design["lag_poles"], float)
        self.reset()

    def reset(self) -> None:
        self.z = np.zeros(N_Z)          # the prior z-(k); the car at rest, biases unknown (0)
        self.posterior = self.z.copy()  # z+(k) of the last update
        self.y_prev: np.ndarray | None = None   # the last readings (the sensors' filter states)

    def lift(self, z: np.ndarray) -> float:
        """d(z): the linear tyre force beyond the static load, which a lifted tyre does not pull."""
        if not self.lift_off:
            return 0.0
        return max(0.0, self.kt * z[2] + self.bt * (z[3] - z[7]) - self.F0)

    def update(self, y: npt.ArrayLike, F: float) -> np.ndarray:
        z = self.z
        y = np.asarray(y, float)
        prev = y if self.y_prev is None else self.y_prev
        self.y_prev = y
        y_fast = (y - self.lag * prev) / (1.0 - self.lag)
        innov = y_fast - self.C @ z - self.D * F - self.H * self.lift(z)
        self.z = z + self.M @ innov
        self.posterior = self.z.copy()
        return self.posterior

    def predict(self, F: float) -> None:
        z = self.z
        self.z = self.Phi @ z + self.Gam * F + self.E * self.lift(z)

    @property
    def x(self) -> np.ndarray:
        """The LQR's state estimate [x1, x2, x3, x4]."""
        return self.z[:N_X]


# --------------------------------------------------------------------------------------------
# fixed-point scaling (docs/estimator.md, "Fixed-point plan") and the CLI
# --------------------------------------------------------------------------------------------
def count_scales(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(state counts, measurement counts) of the fixed-point plan: x1..x4 in the core's state
    counts (state_counts.toml), the biases in the accelerometers' LSBs, f0 in the force count, w
    in x4's; the measurements in the parts' LSBs."""
    c = state_counts()
    s = params.strut_sensors
    z = np.array([c["x1"], c["x2"], c["x3"], c["x4"],
                  s.body_accel_lsb, s.wheel_accel_lsb, c["force"], c["x4"]])
    y = np.array([s.body_accel_lsb, s.wheel_accel_lsb, s.height_lsb])
    return z, y


def scaled(design: dict, params: Params) -> dict:
    """The design's matrices in counts (Phi - I, Gam, E, C, D, H, M) as the fixed-point core
    holds them (plant_sim.control.est_header): per state / sensor count, per N of force."""
    zs, ys = count_scales(params)
    Phi, M, C = (np.asarray(design[k], float) for k in ("Phi", "M", "C"))
    return {"Phi - I": Phi * zs[None, :] / zs[:, None] - np.eye(N_Z),
            "Gam": np.asarray(design["Gam"]) / zs, "E": np.asarray(design["E"]) / zs,
            "C": C * zs[None, :] / ys[:, None], "D": np.asarray(design["D"]) / ys,
            "H": np.asarray(design["H"]) / ys, "M": M * ys[None, :] / zs[:, None]}


def rounded_radius(mats: dict, bits: int | None) -> float:
    """Spectral radius of the error dynamics (I - M C) Phi with the scaled Phi - I, C and M
    rounded to `bits` fractional bits (None: unrounded)."""
    q = (lambda X: X) if bits is None else (lambda X: np.round(X * 2.0 ** bits) / 2.0 ** bits)
    Phi = q(mats["Phi - I"]) + np.eye(N_Z)
    return float(max(abs(np.linalg.eigvals((np.eye(N_Z) - q(mats["M"]) @ q(mats["C"])) @ Phi))))


def time_constants(design: dict) -> list[float]:
    """Time constants (s) of the error dynamics (I - M C) Phi, slowest first: how long the
    estimate takes to forget its start (the first: the bias / offset modes)."""
    Phi, M, C = (np.asarray(design[k], float) for k in ("Phi", "M", "C"))
    ev = np.linalg.eigvals((np.eye(N_Z) - M @ C) @ Phi)
    return sorted((-design["T_s"] / math.log(abs(e)) for e in ev if 0.0 < abs(e) < 1.0), reverse=True)


def explain(design: dict, params: Params, bits: Sequence[int] = (16, 20, 24, 30)) -> str:
    taus = time_constants(design)
    mats = scaled(design, params)
    lines = [f"params={params.name}  design={design['design']}",
             f"spectral radius {design['spectral_radius']:.7f}; slowest time constants "
             + ", ".join(f"{t:.3g} s" for t in taus[:4]),
             "a-posteriori sd: " + ", ".join(f"{n} {v:.3g}" for n, v in zip(STATES, design["sd_post"])),
             "measurement sd (de-lagged, force noise through D): "
             + ", ".join(f"{v:.3g}" for v in design["sd_y"])
             + f"; force sd {design['sd_force']:.3g} N; road velocity variance {design['q_road']:.3g} "
               "(m/s)^2 per sample",
             "low-pass poles (body, wheel, height): " + ", ".join(f"{p:.4f}" for p in design["lag_poles"])]
    for name, X in mats.items():
        nz = np.abs(X[np.abs(X) > 0.0])
        lines.append(f"scaled to counts: {name:<7s} max |entry| {nz.max():.3g}, "
                     f"smallest non-zero {nz.min():.3g}")
    ref = rounded_radius(mats, None)
    lines.append("error dynamics with Phi - I, C, M rounded: " + ", ".join(
        f"{b} bits {rounded_radius(mats, b):.8f}" for b in bits) + f" (unrounded {ref:.8f})")
    return "\n".join(lines)


CLI_ERRORS: tuple[type[Exception], ...] = (EstimatorError, *console.USER_ERRORS)


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="python -m plant_sim.control.estimator",
                                description="steady-state Kalman filter design numbers")
    ap.add_argument("--params", default="seed", help="parameter set name or TOML path")
    ap.add_argument("--estimator", default=str(ESTIMATOR_FILE), help="estimator.toml to use")
    ap.add_argument("--bits", nargs="+", type=int, default=[16, 20, 24, 30],
                    help="fractional bits for the coefficient-rounding check")
    a = ap.parse_args(argv)
    try:
        p = load_params(a.params)
        print(explain(estimator_design(p, path=a.estimator), p, a.bits))
    except CLI_ERRORS as e:
        return console.fail("estimator", e)
    return 0


if __name__ == "__main__":
    sys.exit(main())
