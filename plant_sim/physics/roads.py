"""Road inputs sampled at dt: ISO 8608 random roads, bump, pothole, sine sweep, white road velocity.

Every road is a `Road(t, zr, zr_dot)`: t[k] = k dt, zr[k] the road height under the tyre at t[k], and
zr_dot[k] = (zr(t[k+1]) - zr(t[k])) / dt, the *mean* road velocity over step k. A plant that holds
zr_dot[k] over step k (Plant.step does) therefore sees exactly zr at every sample.

ISO 8608 synthesis (harmonic superposition with random phases). Displacement PSD, one-sided, over
spatial frequency n (cycles/m):  Gd(n) = Gd(n0) (n/n0)^-w, n0 = 0.1 cycles/m, w = 2, with Gd(n0) the
class's geometric mean below. The profile over the drive length Lp = speed*duration is
    zr(s) = sum_i sqrt(2 Gd(n_i) dn) cos(2 pi n_i s + phi_i),   n_i = i dn,  dn = 1/Lp,
phi_i ~ U[0, 2 pi) from numpy's default_rng(seed), n_i restricted to ISO's band [0.011, 2.83]
cycles/m (and to the temporal Nyquist frequency). Because dn = 1/Lp the harmonics are exactly the FFT
bins of the sampled drive, so the sum is evaluated by one inverse FFT (exact, O(N log N)); the profile
is periodic over the drive and its periodogram equals Gd at every harmonic.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from plant_sim.physics.ranges import outside

# ISO 8608:2016, displacement PSD: geometric mean Gd(n0) per class, m^3 (= m^2 per cycle/m).
ISO8608_GD_N0: dict[str, float] = {
    "A": 16e-6,
    "B": 64e-6,
    "C": 256e-6,
    "D": 1024e-6,
    "E": 4096e-6,
}
ISO8608_N0 = 0.1  # cycles/m, reference spatial frequency
ISO8608_W = 2.0  # waviness exponent of the standard's straight-line fit
ISO8608_N_MIN = 0.011  # cycles/m, lower end of the standard's band
ISO8608_N_MAX = 2.83  # cycles/m, upper end of the standard's band
# Class bounds are a factor 2 either side of the geometric mean (A..E adjacent, 4x per class).
ISO8608_CLASS_HALF_WIDTH = 2.0

DEFAULT_DT = 1e-3  # s, the plant/ECU sample period


class RoadError(ValueError):
    """A road spec or road parameter that cannot make a road; the message names the bad value."""


@dataclass(frozen=True)
class Road:
    t: np.ndarray  # s
    zr: np.ndarray  # m
    zr_dot: np.ndarray  # m/s, mean over each step
    spec: str = ""

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else DEFAULT_DT

    def __len__(self) -> int:
        return len(self.t)


EVENT_LEAD_MIN_S = 0.05   # a level lead-in at least this long marks an event road (bump, pothole)


def event_start(road: Road) -> float | None:
    """s, where a road with a level lead-in (a bump, a pothole) leaves level; None for a road that
    is uneven from the start (ISO 8608, sweeps)."""
    moved = np.flatnonzero(road.zr != 0.0)
    if len(moved) == 0:
        return None
    t0 = float(road.t[moved[0]])
    return t0 if t0 >= EVENT_LEAD_MIN_S else None


def _samples(duration: float, dt: float) -> int:
    if not duration > 0.0 or not dt > 0.0:
        raise RoadError(f"duration and dt must be > 0, got duration {duration!r}, dt {dt!r}")
    return int(round(duration / dt))


def _from_heights(z: np.ndarray, dt: float, spec: str) -> Road:
    """z has N+1 samples (t = 0 .. N dt); the road keeps N of them and the mean velocities."""
    n = len(z) - 1
    return Road(t=np.arange(n) * dt, zr=z[:-1].copy(), zr_dot=np.diff(z) / dt, spec=spec)


def iso8608_psd(road_class: str, n: np.ndarray | float) -> np.ndarray:
    """Gd(n), m^3: one-sided displacement PSD of the class's geometric mean."""
    return ISO8608_GD_N0[road_class] * (np.asarray(n) / ISO8608_N0) ** (-ISO8608_W)


def iso8608(
    road_class: str, speed: float, duration: float, dt: float = DEFAULT_DT, seed: int = 0
) -> Road:
    """ISO 8608 class A-E road driven at `speed` (m/s) for `duration` (s), reproducible from seed."""
    road_class = road_class.upper()
    if road_class not in ISO8608_GD_N0:
        raise RoadError(f"ISO 8608 class must be one of {sorted(ISO8608_GD_N0)}, got {road_class!r}")
    if not speed > 0.0:
        raise RoadError(f"speed must be > 0 m/s, got {speed!r}")
    n_samples = _samples(duration, dt)
    length = speed * n_samples * dt  # m, one period of the synthesised profile
    dn = 1.0 / length
    k = np.arange(n_samples // 2 + 1)
    n = k * dn
    n_top = min(ISO8608_N_MAX, 0.5 / (speed * dt))  # no content above the temporal Nyquist rate
    band = (n >= ISO8608_N_MIN) & (n <= n_top)
    if n_samples % 2 == 0:
        band[-1] = False  # the Nyquist bin of an even-length FFT cannot carry a random phase
    amp = np.zeros(len(k))
    amp[band] = np.sqrt(2.0 * iso8608_psd(road_class, n[band]) * dn)
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 2.0 * math.pi, len(k))
    # irfft of X gives (1/N) sum X_k e^{j 2 pi k m/N} (+ conjugates): X_k = N/2 * amp * e^{j phi}.
    spectrum = 0.5 * n_samples * amp * np.exp(1j * phase)
    z = np.fft.irfft(spectrum, n_samples)
    z = np.append(z, z[0])  # periodic: the height after the last step is the first one
    return _from_heights(z, dt, f"iso8608:{road_class}:{speed:g}:{duration:g}:{seed}")


def bump(
    height: float, length: float, speed: float, duration: float, dt: float = DEFAULT_DT,
    start: float = 0.5,
) -> Road:
    """(1 - cos) bump of `height` (m, negative for a dip) and `length` (m) reached at t = start (s)."""
    n_samples = _samples(duration, dt)
    t = np.arange(n_samples + 1) * dt
    s = speed * (t - start)  # m travelled past the bump's start
    inside = (s >= 0.0) & (s <= length)
    z = np.where(inside, 0.5 * height * (1.0 - np.cos(2.0 * math.pi * s / length)), 0.0)
    return _from_heights(z, dt, f"bump:{height:g}:{length:g}:{speed:g}:{duration:g}:{start:g}")


def pothole(
    depth: float, length: float, speed: float, duration: float, dt: float = DEFAULT_DT,
    start: float = 0.5, edge: float = 0.05,
) -> Road:
    """Flat-bottomed pothole `depth` (m, > 0 down) and `length` (m) with half-cosine edges of
    `edge` m (a vertical edge would need an infinite road velocity), entered at t = start."""
    if not 0.0 < 2.0 * edge <= length:
        raise RoadError(f"pothole needs 0 < 2*edge <= length, got edge {edge!r}, length {length!r}")
    n_samples = _samples(duration, dt)
    t = np.arange(n_samples + 1) * dt
    s = speed * (t - start)
    down = np.clip(s / edge, 0.0, 1.0)
    up = np.clip((s - (length - edge)) / edge, 0.0, 1.0)
    shape = 0.5 * (1.0 - np.cos(math.pi * down)) - 0.5 * (1.0 - np.cos(math.pi * up))
    z = -depth * shape
    return _from_heights(z, dt, f"pothole:{depth:g}:{length:g}:{speed:g}:{duration:g}:{start:g}")


def sine_sweep(
    amplitude: float, f_start: float, f_end: float, duration: float, dt: float = DEFAULT_DT
) -> Road:
    """Exponential sine sweep of road height amplitude (m) from f_start to f_end (Hz)."""
    if not (f_start > 0.0 and f_end > 0.0):
        raise RoadError(f"sweep frequencies must be > 0 Hz, got {f_start!r}, {f_end!r}")
    n_samples = _samples(duration, dt)
    t = np.arange(n_samples + 1) * dt
    T = n_samples * dt
    if math.isclose(f_start, f_end):
        phase = 2.0 * math.pi * f_start * t
    else:
        r = math.log(f_end / f_start)
        phase = 2.0 * math.pi * f_start * T / r * (np.exp(r * t / T) - 1.0)
    z = amplitude * np.sin(phase)
    return _from_heights(z, dt, f"sweep:{amplitude:g}:{f_start:g}:{f_end:g}:{duration:g}")


def white_velocity(intensity: float, duration: float, dt: float = DEFAULT_DT, seed: int = 0) -> Road:
    """Road velocity as (band-limited) white noise of two-sided intensity W (m^2/s): each step's
    mean velocity is N(0, W/dt), so the integrated height is a Wiener process with variance W t."""
    n_samples = _samples(duration, dt)
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(n_samples) * math.sqrt(intensity / dt)
    z = np.concatenate(([0.0], np.cumsum(v) * dt))
    return _from_heights(z, dt, f"white:{intensity:g}:{duration:g}:{seed}")


def zero(duration: float, dt: float = DEFAULT_DT) -> Road:
    """Flat road."""
    return _from_heights(np.zeros(_samples(duration, dt) + 1), dt, f"zero:{duration:g}")


# kind: (function, field types, required fields, usage, each field's key in ranges.toml [road]
# (None: not a physical quantity))
_SPECS: dict[str, tuple[Callable[..., Road], tuple[type, ...], int, str, tuple[str | None, ...]]] = {
    "iso8608": (iso8608, (str, float, float, int), 3, "iso8608:CLASS:SPEED:DURATION[:SEED]",
                (None, "speed", "duration", None)),
    "bump": (bump, (float, float, float, float, float), 4, "bump:HEIGHT:LENGTH:SPEED:DURATION[:START]",
             ("height", "length", "speed", "duration", "start")),
    "pothole": (pothole, (float,) * 6, 4, "pothole:DEPTH:LENGTH:SPEED:DURATION[:START[:EDGE]]",
                ("depth", "length", "speed", "duration", "start", "edge")),
    "sweep": (sine_sweep, (float,) * 4, 4, "sweep:AMPLITUDE:F_START:F_END:DURATION",
              ("amplitude", "frequency", "frequency", "duration")),
    "white": (white_velocity, (float, float, int), 2, "white:INTENSITY:DURATION[:SEED]",
              ("intensity", "duration", None)),
    "zero": (zero, (float,), 1, "zero:DURATION", ("duration",)),
}


def from_spec(spec: str, dt: float = DEFAULT_DT) -> Road:
    """Road from a CLI string, e.g. 'iso8608:C:20:10:1' (class C, 20 m/s, 10 s, seed 1),
    'bump:0.05:2:10:3', 'pothole:0.04:0.5:10:3', 'sweep:0.005:0.5:25:20', 'white:1e-4:60:0',
    'zero:5'. SI units (m, m/s, s, Hz)."""
    kind, *fields_ = spec.strip().split(":")
    if kind not in _SPECS:
        raise RoadError(f"unknown road kind {kind!r} in {spec!r}; valid kinds: {', '.join(sorted(_SPECS))} "
                        f"(e.g. iso8608:C:20:10:1)")
    fn, types, n_required, usage, keys = _SPECS[kind]
    if not n_required <= len(fields_) <= len(types):
        raise RoadError(f"road spec {spec!r}: expected {usage}")
    try:
        args = [ty(v) for ty, v in zip(types, fields_)]
    except ValueError:
        raise RoadError(f"road spec {spec!r}: expected {usage}") from None
    for key, val in zip(keys, args):
        bad = key and outside("road", key, val)
        if bad:
            raise RoadError(f"road spec {spec!r}: {bad}")
    if kind in ("iso8608", "white"):
        seed = args.pop() if len(args) == len(types) else 0
        return fn(*args, dt=dt, seed=seed)
    n_pos = n_required
    kwargs = {}
    if kind in ("bump", "pothole"):
        names = ["start", "edge"]
        for name, val in zip(names, args[n_pos:]):
            kwargs[name] = val
        args = args[:n_pos]
    return fn(*args, dt=dt, **kwargs)
