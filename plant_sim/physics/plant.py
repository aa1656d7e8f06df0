"""Full nonlinear plant: 2-DOF quarter car + electro-hydraulic actuator (docs/architecture.md).

State s = [x1, x2, x3, x4, Pl] with x = [zs-zu, zs', zu-zr, zu'] from static equilibrium (gravity is
balanced by the springs there, so it only appears in the tyre lift-off threshold) and Pl the load
pressure. Between events the plant is linear in s except for the orifice flow q(Pl):

    x' = A_m x + B Ap Pl + L_m zr' + c_m          (A_m, L_m, c_m: the mode's quarter car)
    Pl' = (4 beta/V) (q - L Pl - Ap kas (x2 - x4))

Piecewise-linear modes ("events"), each an exact linear system:
  * end-stop contact when |x1| > stroke: a stiff contact spring k_stop acts in parallel with ks;
  * tyre lift-off: the tyre cannot pull, so when kt x3 + bt (x4 - zr') reaches the static load
    (ms+mu) g the tyre force is replaced by the constant static load (wheel in free flight);
  * relief: at |Pl| = p_relief with the flow still pushing outward, Pl is held (cross-port relief
    valve); the bound p_relief < Ps keeps sqrt(Ps - sgn(xv) Pl) real.

Integrator (exponential, "ETD2"-like): within a (sub)step of length h with u and zr' held, the linear
part is propagated exactly by the precomputed matrix exponential of the augmented system
[s; q; zr'; 1] (zero-order hold for zr' and constants). The orifice flow q(Pl(t)) is the only
non-held input; sgn(xv) is constant over the step (u is held) and q is taken as
    q(t) = q1 + (q0 - q1) phi(t),   phi = (e^{-a t} - e^{-a h}) / (1 - e^{-a h}),  a = 4 beta L / V,
q0 = q(Pl_start), q1 = q(Pl_end) from a predictor (q held at q0) and one corrector pass: Pl relaxes
to its new level at the leakage pole, so q does too (for a h -> 0, phi is the linear first-order
hold). Its response is integrated exactly as well (one extra precomputed column). The stiff pressure
pole is therefore exact; the error is that of the hold shape in the weak q-Pl coupling. A step is
taken in one piece when its mode (stop contact, tyre on road, relief) is the same at its start and
end; otherwise it is redone in EVENT_SUBSTEPS sub-steps with mode detection at each sub-step start
(event time error <= dt/EVENT_SUBSTEPS). A mode excursion that starts and ends inside one step is
not seen (shorter than 1 ms). Measured error: tests/python/test_plant_integrator.py.
All per-step arithmetic is scalar Python floats: numpy call overhead would dominate at this size.
"""
from __future__ import annotations

import math
from typing import Literal

import numpy as np
from scipy.linalg import expm

from plant_sim.physics.actuator import valve_coefficient
from plant_sim.physics.params import Params
from plant_sim.physics.quarter_car import static_tyre_load

# Numerical settings (not physics, so not in the parameter files).
EVENT_SUBSTEPS = 10  # sub-steps of a step that meets an event: 100 us event timing at dt = 1 ms
BYPASS_LEVELS = 32  # bypass opening held per step at one of these fractions (cached matrices per level)
_LINEAR_HOLD_LIMIT = 1e-6  # a*h below this: the exponential hold is the linear one (no 0/0)
_COEFF_CACHE: dict[tuple, dict[tuple, tuple]] = {}


ActuatorKind = Literal["hydraulic", "ideal"]    # u is the valve voltage / the force


class Plant:
    """Quarter car + actuator. `actuator="hydraulic"`: u is the valve voltage (V); `"ideal"`: u is
    the actuator force (N), applied exactly (Pl = u/Ap held over the step)."""

    def __init__(
        self,
        params: Params,
        dt: float = 1e-3,
        actuator: ActuatorKind = "hydraulic",
        tyre_lift_off: bool = True,
    ) -> None:
        if actuator not in ("hydraulic", "ideal"):
            raise ValueError(f"actuator must be 'hydraulic' or 'ideal', got {actuator!r}")
        if not dt > 0.0:
            raise ValueError("dt must be > 0")
        self.params = params
        self.dt = float(dt)
        self.actuator = actuator
        self._hydraulic = actuator == "hydraulic"
        veh, act = params.vehicle, params.actuator
        self._ms, self._mu = veh.ms, veh.mu
        self._ks, self._bs, self._kt, self._bt = veh.ks, veh.bs, veh.kt, veh.bt
        self._Ap = act.Ap
        self._kv = valve_coefficient(act)
        self._xv_per_volt = act.ksv * act.ka
        self._Ps = act.Ps
        self._v_max = act.v_max
        self._stroke = act.stroke
        self._k_stop = act.k_stop
        # The ideal actuator has no hydraulics, hence no relief limit on its force.
        self._p_relief = act.p_relief if self._hydraulic else math.inf
        self._kP = 4.0 * act.beta / act.V
        self._leak = act.leakage
        byp = params.bypass
        self._Lb = byp.flow_coefficient
        self._b_open_rate = self.dt / byp.open_time    # opening fraction per step, commanded open
        self._b_close_rate = self.dt / byp.close_time  # ... commanded closed
        self._piston = act.Ap * act.kas
        self._F_static = static_tyre_load(veh)
        self._q_size = self._kv * self._xv_per_volt * self._v_max * math.sqrt(self._Ps)  # m^3/s
        # tyre_lift_off=False keeps the paper's linear tyre (it can pull): the lift-off threshold
        # is never reached and tyre_force may go negative.
        self._lift_on = bool(tyre_lift_off)
        self._lift = self._F_static if self._lift_on else math.inf
        # Discretised modes are shared by every Plant of the same physics (expm is ~0.1 ms each).
        self._cache = _COEFF_CACHE.setdefault((veh, act, byp, self._hydraulic), {})
        self._h_sub = self.dt / EVENT_SUBSTEPS
        # Per bypass level: nominal-mode coefficients and per-mode lookups of this instance
        # (mode tuple -> flat coefficients), filled on first use.
        self._lv_nominal: dict[int, tuple] = {}
        self._lv_full: dict[int, dict[tuple, tuple]] = {}
        self._lv_sub: dict[int, dict[tuple, tuple]] = {}
        self._level = -1
        self._set_level(0)
        self.reset()

    def _set_level(self, level: int) -> None:
        """Hold the bypass at level/BYPASS_LEVELS open for the coming step: the continuity's
        leakage becomes L + b Lb (the exact integrator's matrices are cached per level)."""
        self._level = level
        self._leak_now = self._leak + (level / BYPASS_LEVELS) * self._Lb if level else self._leak
        if level not in self._lv_nominal:
            self._lv_full[level] = {}
            self._lv_sub[level] = {}
            self._lv_nominal[level] = self._coeffs(self.dt, 0, True, not self._hydraulic)
        self._nominal_full = self._lv_nominal[level]
        self._full = self._lv_full[level]
        self._sub = self._lv_sub[level]

    def discretise_levels(self) -> None:
        """Discretise the nominal mode of every bypass level now rather than on the level's first
        step (two matrix exponentials each, ~2 ms natively and far more under an emulator): for a
        timed loop such as the HIL node's. The same cached matrices, so the same results."""
        level = self._level
        for lv in range(BYPASS_LEVELS + 1):
            self._set_level(lv)
        self._set_level(level)

    # ------------------------------------------------------------------ discretisation
    def _continuous(self, stop: int, tyre_on: bool, frozen: bool) -> np.ndarray:
        """Augmented continuous matrix of [x1, x2, x3, x4, Pl | q, zr', 1] for one mode."""
        ms, mu, bs = self._ms, self._mu, self._bs
        ks = self._ks + (self._k_stop if stop else 0.0)
        f0 = stop * self._k_stop * self._stroke  # contact spring preload at the stop: N
        kt = self._kt if tyre_on else 0.0
        bt = self._bt if tyre_on else 0.0
        lift = 0.0 if tyre_on else self._F_static  # airborne: tyre deviation force = static load
        M = np.zeros((8, 8))
        M[0, 1], M[0, 3] = 1.0, -1.0
        M[1, :5] = [-ks / ms, -bs / ms, 0.0, bs / ms, self._Ap / ms]
        M[1, 7] = f0 / ms
        M[2, 3], M[2, 6] = 1.0, -1.0
        M[3, :5] = [ks / mu, bs / mu, -kt / mu, -(bs + bt) / mu, -self._Ap / mu]
        M[3, 6] = bt / mu
        M[3, 7] = (-f0 - lift) / mu
        if not frozen:
            kP = self._kP
            M[4, :5] = [0.0, -kP * self._piston, 0.0, kP * self._piston, -kP * self._leak_now]
            M[4, 5] = kP
        return M

    def _expm(self, M: np.ndarray, h: float) -> np.ndarray:
        """expm(M h) computed on the balanced matrix D M D^-1 (states in units of their typical
        size: Pl in Pa against velocities in m/s spans 1e10 and makes scaling-and-squaring slow
        and less accurate), then transformed back: expm(M h) = D^-1 expm(D M D^-1 h) D."""
        n = M.shape[0]
        size = np.ones(n)
        size[4] = self._Ps  # Pa
        if n > 5:
            size[5] = self._q_size  # m^3/s, orifice flow input
        d = 1.0 / size
        Ms = (M * d[:, None]) * size[None, :]
        return (expm(Ms * h) * size[:, None]) * d[None, :]

    def _coeffs(self, h: float, stop: int, tyre_on: bool, frozen: bool) -> tuple:
        """Flat tuple: Phi (25, row-major), then per row the coefficients of q0 (held), zr', the
        constant input and (q1 - q0) (the flow hold's change over the step) (20)."""
        key = (h, stop, tyre_on, frozen, self._level)
        c = self._cache.get(key)
        if c is not None:
            return c
        M = self._continuous(stop, tyre_on, frozen)
        E = self._expm(M, h)
        # Hold of q between q0 = q(Pl_start) and q1 = q(Pl_end): q(t) = q1 + (q0 - q1) phi(t),
        # phi(t) = (e^{-a t} - e^{-a h}) / (1 - e^{-a h}) going 1 -> 0 with the leakage pole a:
        # Pl (hence q) moves to its new level at that rate, and for a h -> 0 phi is the linear
        # (first-order) hold. Response to e^{-a t}: extra state w' = -a w, w(0) = 1, feeding q.
        a = self._kP * self._leak_now
        E0 = E[:5, 5]
        if frozen or a * h < _LINEAR_HOLD_LIMIT:
            M9 = np.zeros((9, 9))  # first-order hold: w' = 1/h from w(0) = 0 gives the ramp t/h
            M9[:5, :5] = M[:5, :5]
            M9[:5, 5] = M[:5, 5]
            M9[5, 8] = 1.0 / h
            ramp = self._expm(M9, h)[:5, 8]
        else:
            M6 = np.zeros((6, 6))
            M6[:5, :5] = M[:5, :5]
            M6[:5, 5] = M[:5, 5]
            M6[5, 5] = -a
            g_exp = self._expm(M6, h)[:5, 5]
            decay = math.exp(-a * h)
            g_phi = (g_exp - decay * E0) / (1.0 - decay)
            ramp = E0 - g_phi  # coefficient of (q1 - q0)
        out: list[float] = []
        for i in range(5):
            out.extend(float(E[i, j]) for j in range(5))
        for i in range(5):
            out.extend((float(E[i, 5]), float(E[i, 6]), float(E[i, 7]), float(ramp[i])))
        c = tuple(out)
        self._cache[key] = c
        return c

    # ------------------------------------------------------------------ state
    def reset(self, x0: np.ndarray | None = None, p_load: float = 0.0,
              bypass_opening: float = 0.0) -> None:
        """Back to t = 0 at static equilibrium (or at x0 / p_load), with event counters cleared;
        the bypass valve at `bypass_opening` (0 closed .. 1 open)."""
        if not 0.0 <= bypass_opening <= 1.0:
            raise ValueError("bypass_opening must be in [0, 1]")
        self._b = float(bypass_opening)
        if not abs(p_load) <= self._p_relief:
            raise ValueError(f"|p_load| must be <= p_relief ({self._p_relief:g} Pa)")
        if x0 is None:
            self._s = [0.0, 0.0, 0.0, 0.0, float(p_load)]
        else:
            x = [float(v) for v in x0]
            if len(x) != 4:
                raise ValueError("x0 must have 4 elements")
            self._s = x + [float(p_load)]
        self._t = 0.0
        self._k = 0
        self._zrd = 0.0
        self._force = self._Ap * self._s[4]
        self._saturated = False
        self.events = {"valve_saturation": 0, "end_stop": 0, "relief": 0, "lift_off": 0}
        self._update_outputs()

    @property
    def x(self) -> np.ndarray:
        s = self._s
        return np.array(s[:4])

    @property
    def state(self) -> tuple[float, float, float, float]:
        """x as a tuple of floats (cheaper than .x inside per-step loops)."""
        s = self._s
        return (s[0], s[1], s[2], s[3])

    @property
    def force(self) -> float:
        return self._force

    @property
    def p_load(self) -> float:
        return self._s[4]

    @property
    def sprung_accel(self) -> float:
        return self._accel

    @property
    def unsprung_accel(self) -> float:
        """m/s^2, zu'': the tyre's deviation from the static load is the only external force on the
        two masses (the suspension and end-stop forces are internal), ms zs'' + mu zu'' = F_t - F_0."""
        return (self._tyre_force - self._F_static - self._ms * self._accel) / self._mu

    @property
    def tyre_force(self) -> float:
        """N, total tyre-road contact force (>= 0; 0 while airborne)."""
        return self._tyre_force

    @property
    def t(self) -> float:
        return self._t

    @property
    def bypass_opening(self) -> float:
        """Opening of the bypass valve, 0 (closed, energised) .. 1 (open, the passive path)."""
        return self._b

    @property
    def saturated(self) -> bool:
        return self._saturated

    def _stop_side(self, x1: float) -> int:
        if x1 > self._stroke:
            return 1
        if x1 < -self._stroke:
            return -1
        return 0

    def _update_outputs(self) -> None:
        x1, x2, x3, x4, P = self._s
        f_stop = 0.0
        side = self._stop_side(x1)
        if side:
            f_stop = -self._k_stop * (x1 - side * self._stroke)
        self._accel = (-self._ks * x1 - self._bs * (x2 - x4) + self._Ap * P + f_stop) / self._ms
        dev = self._kt * x3 + self._bt * (x4 - self._zrd)
        self._tyre_force = self._F_static - dev
        if self._lift_on and self._tyre_force < 0.0:
            self._tyre_force = 0.0

    # ------------------------------------------------------------------ integration
    def _mode(self, x1: float, x2: float, x3: float, x4: float, P: float, zrd: float,
              q: float) -> tuple[int, bool, bool]:
        """(stop side, tyre on road, Pl frozen) at a state; q is the orifice flow there."""
        stroke = self._stroke
        stop = 1 if x1 > stroke else (-1 if x1 < -stroke else 0)
        tyre_on = self._kt * x3 + self._bt * (x4 - zrd) < self._lift
        if not self._hydraulic:
            return stop, tyre_on, True
        pr = self._p_relief
        # At the relief setting with the net flow still pushing outward the relief valve holds Pl.
        frozen = (P >= pr or P <= -pr) and (q - self._leak_now * P - self._piston * (x2 - x4)) * P >= 0.0
        return stop, tyre_on, frozen

    def _advance(self, c: tuple, kvx: float, sg: float, zrd: float, frozen: bool) -> list[float]:
        """One (sub)step with coefficients c from the current state; returns the new state."""
        x1, x2, x3, x4, P = self._s
        if frozen:
            q0 = dq = 0.0
        else:
            q0 = kvx * math.sqrt(self._Ps - sg * P)
        n4 = (c[20] * x1 + c[21] * x2 + c[22] * x3 + c[23] * x4 + c[24] * P
              + c[41] * q0 + c[42] * zrd + c[43])
        if not frozen:
            # Predicted end pressure (clamped into the orifice's domain) gives q1 for the hold.
            pr = self._p_relief
            p_end = pr if n4 > pr else (-pr if n4 < -pr else n4)
            dq = kvx * math.sqrt(self._Ps - sg * p_end) - q0
            p_end = n4 + c[44] * dq  # second pass: q1 from the corrected end pressure
            p_end = pr if p_end > pr else (-pr if p_end < -pr else p_end)
            dq = kvx * math.sqrt(self._Ps - sg * p_end) - q0
            n4 += c[44] * dq
        return [
            c[0] * x1 + c[1] * x2 + c[2] * x3 + c[3] * x4 + c[4] * P
            + c[25] * q0 + c[26] * zrd + c[27] + c[28] * dq,
            c[5] * x1 + c[6] * x2 + c[7] * x3 + c[8] * x4 + c[9] * P
            + c[29] * q0 + c[30] * zrd + c[31] + c[32] * dq,
            c[10] * x1 + c[11] * x2 + c[12] * x3 + c[13] * x4 + c[14] * P
            + c[33] * q0 + c[34] * zrd + c[35] + c[36] * dq,
            c[15] * x1 + c[16] * x2 + c[17] * x3 + c[18] * x4 + c[19] * P
            + c[37] * q0 + c[38] * zrd + c[39] + c[40] * dq,
            n4,
        ]

    def step(self, u: float, zr_dot: float, bypass_open: bool = False) -> None:
        """Advance one dt with u (V or N) and the road velocity zr_dot (m/s) held; bypass_open
        commands the bypass valve open (False: energised, closed). The valve travels at
        1/open_time or 1/close_time; the step holds its mean opening over the step, quantised to
        BYPASS_LEVELS (the ideal actuator has no hydraulics and ignores it)."""
        if not (-math.inf < u < math.inf and -math.inf < zr_dot < math.inf):
            raise ValueError(f"Plant.step: non-finite input u={u!r}, zr_dot={zr_dot!r}")
        b0 = self._b
        if bypass_open:
            b1 = b0 + self._b_open_rate
            b1 = 1.0 if b1 > 1.0 else b1
        else:
            b1 = b0 - self._b_close_rate
            b1 = 0.0 if b1 < 0.0 else b1
        self._b = b1
        if self._hydraulic:
            level = round(0.5 * (b0 + b1) * BYPASS_LEVELS)
            if level != self._level:
                self._set_level(level)
        s = self._s
        self._zrd = zr_dot
        ev = self.events
        if self._hydraulic:
            v = u
            valve_sat = False
            if v > self._v_max:
                v, valve_sat = self._v_max, True
            elif v < -self._v_max:
                v, valve_sat = -self._v_max, True
            if valve_sat:
                ev["valve_saturation"] += 1
            kvx = self._kv * self._xv_per_volt * v
            # sgn(xv) is fixed for the whole step: pick the orifice branch once.
            sg = 1.0 if kvx >= 0.0 else -1.0
        else:
            valve_sat = False
            s[4] = u / self._Ap
            kvx, sg = 0.0, 0.0  # no orifice: sg = 0 keeps its (unused) root real for any force
        x1, x2, x3, x4, P = s
        stroke, pr = self._stroke, self._p_relief
        # Fast path, nominal mode (no stop contact, tyre on road, Pl inside the relief setting):
        # one exact step, inlined (this is nearly every step of a normal drive).
        if (
            -stroke <= x1 <= stroke
            and self._kt * x3 + self._bt * (x4 - zr_dot) < self._lift
            and -pr <= P <= pr
        ):
            c = self._nominal_full
            q0 = kvx * math.sqrt(self._Ps - sg * P)
            n4 = (c[20] * x1 + c[21] * x2 + c[22] * x3 + c[23] * x4 + c[24] * P
                  + c[41] * q0 + c[42] * zr_dot + c[43])
            if -pr <= n4 <= pr:
                dq = kvx * math.sqrt(self._Ps - sg * n4) - q0
                p1 = n4 + c[44] * dq  # second pass: q1 from the corrected end pressure
                if -pr <= p1 <= pr:
                    dq = kvx * math.sqrt(self._Ps - sg * p1) - q0
                n0 = (c[0] * x1 + c[1] * x2 + c[2] * x3 + c[3] * x4 + c[4] * P
                      + c[25] * q0 + c[26] * zr_dot + c[27] + c[28] * dq)
                n1 = (c[5] * x1 + c[6] * x2 + c[7] * x3 + c[8] * x4 + c[9] * P
                      + c[29] * q0 + c[30] * zr_dot + c[31] + c[32] * dq)
                n2 = (c[10] * x1 + c[11] * x2 + c[12] * x3 + c[13] * x4 + c[14] * P
                      + c[33] * q0 + c[34] * zr_dot + c[35] + c[36] * dq)
                n3 = (c[15] * x1 + c[16] * x2 + c[17] * x3 + c[18] * x4 + c[19] * P
                      + c[37] * q0 + c[38] * zr_dot + c[39] + c[40] * dq)
                n4 = n4 + c[44] * dq
                if (
                    -stroke <= n0 <= stroke
                    and self._kt * n2 + self._bt * (n3 - zr_dot) < self._lift
                    and -pr <= n4 <= pr
                ):
                    s[0], s[1], s[2], s[3], s[4] = n0, n1, n2, n3, n4
                    self._finish(valve_sat, False)
                    return
        # Any other mode: one exact step in that mode if the mode holds at the end too,
        # otherwise the step in sub-steps with mode detection.
        # (|Pl| <= p_relief always holds between steps; the ideal actuator has sg = 0.)
        mode = self._mode(x1, x2, x3, x4, P, zr_dot, kvx * math.sqrt(self._Ps - sg * P))
        cm = self._full.get(mode)
        if cm is None:
            cm = self._full[mode] = self._coeffs(self.dt, *mode)
        new = self._advance(cm, kvx, sg, zr_dot, mode[2])
        n4 = new[4]
        if (-pr <= n4 <= pr or mode[2]) and self._mode(
                new[0], new[1], new[2], new[3], n4, zr_dot,
                kvx * math.sqrt(self._Ps - sg * n4)) == mode:
            s[:] = new
            hits = (mode[0] != 0, not mode[1], mode[2] and self._hydraulic)
        else:
            hits = self._substeps(kvx, sg, zr_dot)
        if hits[0]:
            ev["end_stop"] += 1
        if hits[1]:
            ev["lift_off"] += 1
        if hits[2]:
            ev["relief"] += 1
        self._finish(valve_sat, hits[0] or hits[2])

    def _substeps(self, kvx: float, sg: float, zrd: float) -> tuple[bool, bool, bool]:
        """The step in EVENT_SUBSTEPS pieces with mode detection at each; returns whether an
        end-stop, lift-off or the relief limit was active in any of them."""
        s = self._s
        h = self._h_sub
        sub = self._sub
        pr = self._p_relief
        stop_hit = lift_hit = relief_hit = False
        for _ in range(EVENT_SUBSTEPS):
            x1, x2, x3, x4, P = s
            mode = self._mode(x1, x2, x3, x4, P, zrd, kvx * math.sqrt(self._Ps - sg * P))
            c = sub.get(mode)
            if c is None:
                c = sub[mode] = self._coeffs(h, *mode)
            stop, tyre_on, frozen = mode
            new = self._advance(c, kvx, sg, zrd, frozen)
            if new[4] > pr or new[4] < -pr:  # reached the relief setting within the sub-step
                new[4] = pr if new[4] > pr else -pr
                relief_hit = True
            s[:] = new
            stop_hit = stop_hit or stop != 0
            lift_hit = lift_hit or not tyre_on
            relief_hit = relief_hit or (frozen and self._hydraulic)
        return stop_hit, lift_hit, relief_hit

    def _finish(self, valve_sat: bool, event: bool) -> None:
        self._k += 1
        self._t = self._k * self.dt
        self._force = self._Ap * self._s[4]
        x1, x2, x3, x4, P = self._s
        # An end-stop reached in the step's last sub-step counts too.
        self._saturated = valve_sat or event or not -self._stroke <= x1 <= self._stroke
        # Outputs at the end of the step (inline of _update_outputs for the nominal case).
        if -self._stroke <= x1 <= self._stroke:
            self._accel = (-self._ks * x1 - self._bs * (x2 - x4) + self._Ap * P) / self._ms
            dev = self._kt * x3 + self._bt * (x4 - self._zrd)
            self._tyre_force = self._F_static - dev if dev < self._lift else 0.0
        else:
            self._update_outputs()


def reference_rhs(params: Params, actuator: str, s: np.ndarray, u: float, zr_dot: float,
                  bypass_opening: float = 0.0) -> list[float]:
    """ds/dt of the same model written directly from the equations (no matrices, no modes): the
    reference for solve_ivp in tests and in scripts/bench_plant.py. Relief is not modelled here
    (the reference is for runs that stay inside it); u is saturated like the plant does."""
    veh, act = params.vehicle, params.actuator
    x1, x2, x3, x4, P = (float(v) for v in s)
    if actuator == "ideal":
        fa, dP = u, 0.0
    else:
        v = min(max(u, -act.v_max), act.v_max)
        xv = act.ksv * act.ka * v
        sg = 1.0 if xv >= 0.0 else -1.0
        dp = act.Ps - sg * P  # > 0 in the plant (relief); trial stages of a solver may overshoot:
        q = valve_coefficient(act) * xv * math.copysign(math.sqrt(abs(dp)), dp)  # flow reverses
        leak = act.leakage + bypass_opening * params.bypass.flow_coefficient
        dP = 4.0 * act.beta / act.V * (q - leak * P - act.Ap * act.kas * (x2 - x4))
        fa = act.Ap * P
    f_stop = 0.0
    if x1 > act.stroke:
        f_stop = -act.k_stop * (x1 - act.stroke)
    elif x1 < -act.stroke:
        f_stop = -act.k_stop * (x1 + act.stroke)
    f_susp = veh.ks * x1 + veh.bs * (x2 - x4) - f_stop  # N, spring + damper + stop, pushing apart
    f_tyre = min(veh.kt * x3 + veh.bt * (x4 - zr_dot), static_tyre_load(veh))  # cannot pull
    return [
        x2 - x4,
        (-f_susp + fa) / veh.ms,
        x4 - zr_dot,
        (f_susp - fa - f_tyre) / veh.mu,
        dP,
    ]
