"""Float golden model of the controller in docs/control-law.md (LQR + discrete TDC force loop +
the active/passive mode scheduler).

The fixed-point firmware core is tested against this class through tests/vectors/*.csv, so the
steps below follow the contract one for one, in its order. Inputs are the decoded (quantised) bus
values in SI units; outputs r [N] and u [V] (u = u_a, saturated, before any supervisor ramp) and
the attribute `strut_active` after each step: the bypass request (True = bypass closed, the strut
runs active; False = bypass open, the passive path, and u = the flow-follow voltage c/b vrel).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

MODES = ("tdc", "open_loop")
AGE_MAX = 255            # periods since a valve limit, saturating (firmware/core/ctl.c)
SCHED_AGE_MAX = 65535    # periods since the last mode switch, saturating (uint16 in the core)
CLEAN_AGE_MAX = 65535    # loop periods since the last input fault, saturating (uint16)


def _sat(v: float, lim: float) -> float:
    return lim if v > lim else (-lim if v < -lim else v)


class GoldenController:
    def __init__(self, config: dict):
        c = config
        self.K = np.asarray(c["K"], float).reshape(4)
        self.F_lim = float(c["force_limit_N"])
        self.v_max = float(c["v_max_V"])
        self.T = float(c["T_s"])
        self.km = self.T / float(c["tau_m_s"])          # T/tau_m
        self.ke = self.T / float(c["tau_e_s"])          # T/tau_e
        self.g = float(c["tdc_gain_V_per_N"])
        self.cT = float(c["piston_comp_N_per_mps"])
        self.phi_hat = float(c["phi_hat"])               # one-period pole estimate, [0, 1]
        self.lead = float(c["piston_lead"])              # piston-velocity prediction, periods
        # oscillation monitor (docs/control-law.md, "Oscillation monitor")
        self.osc_thr = float(c["osc_du_thr_V"])
        self.osc_trip = float(c["osc_trip"])
        self.osc_window = int(c["osc_window"])
        self.osc_swing = float(c["osc_swing"]) * self.v_max   # V
        self.osc_memory = 2 ** int(c["osc_shift"])            # periods, the filter's constant
        self.osc_alpha = 1.0 / self.osc_memory
        self.osc_max_level = int(c["osc_max_level"])
        # mode scheduler (docs/control-law.md, "Mode scheduler"): demand in m/s of piston velocity
        # (a config without the sched_* keys, e.g. a hand-made test law, runs active throughout)
        self.sched_on = bool(c.get("sched_enabled", False))
        if self.sched_on:
            self.sched_leak = float(c["sched_leak_mps_per_N"])
            self.sched_slow = float(c["sched_slow_mps"])
            self.sched_fast = float(c["sched_fast_mps"])
            self.sched_alpha = 2.0 ** -int(c["sched_shift"])
            self.sched_off = float(c["sched_off_share"])
            self.sched_on_share = float(c["sched_on_share"])
            self.sched_dwell = int(c["sched_dwell_periods"])
            self.sched_step = float(c["sched_step_m"])   # road step: |x3(k) - x3(k-1)|, m
            # road step, second cue: the estimator's wheel-accel innovation below -this (Q16.16
            # counts as est.c holds it; 0 = off) and the settling periods after a (re)start
            self.sched_wheel_innov = int(c.get("sched_wheel_innov_q16", 0))
            self.sched_settle = int(c.get("sched_settle_periods", 0))
            self.sched_zero_shift = int(c.get("sched_zero_shift", 0))   # ecu.c force_zeroed
            # the wheel cue's roughness gate (Q16.16 counts of the filtered |innovation|, 0 = no
            # gate; filter 2^-shift) and the dwell age a road step restarts at (sched_dwell - the
            # passive window after a step; 0 = the whole dwell)
            self.sched_cue_rough = int(c.get("sched_cue_rough_q16", 0))
            self.sched_cue_shift = int(c.get("sched_cue_rough_shift", 1))
            self.sched_step_age = self.sched_dwell - int(c.get("sched_step_dwell_periods", self.sched_dwell))
            # the tyre's re-contact after a road step's trip (wheel innovation above +this, Q16.16
            # counts, 0 = off) ends the passive window at most contact_dwell periods later
            self.sched_contact = int(c.get("sched_contact_innov_q16", 0))
            self.sched_contact_age = self.sched_dwell - int(c.get("sched_contact_dwell_periods",
                                                                  self.sched_dwell))
            # a road step's trip: the valve at 0 V, not the follow, until the dwell's age is this
            self.sched_step_zero_age = self.sched_step_age + int(c.get("sched_step_zero_periods", 0))
        self.close_periods = int(c.get("bypass_close_periods", 0))
        self.ol_gain = float(c["open_loop_gain_V_per_N"])
        self.ol_piston = float(c["open_loop_piston_V_per_mps"])
        self.mode = c["mode"]
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if not (0.0 < self.km <= 1.0 and 0.0 < self.ke <= 1.0):
            raise ValueError("need 0 < T/tau_m <= 1 and 0 < T/tau_e <= 1")
        if not 0.0 <= self.phi_hat <= 1.0:
            raise ValueError(f"need 0 <= phi_hat <= 1, got {self.phi_hat}")
        self.reset()

    def reset(self) -> None:
        self._started = False
        self.detune = 0          # halvings of the TDC feedback applied (the monitor's level)
        self.detune_kept = 0     # of them, from trips on clean inputs (the actuator's level)
        self.clean_age = CLEAN_AGE_MAX   # loop periods since the last input fault
        self.du_prev = 0.0
        self.osc_share = 0.0
        self.pos_age = self.neg_age = AGE_MAX
        self.xm = 0.0
        self.u_a = 0.0
        self.F_prev = 0.0
        self.vrel_prev = 0.0
        self.dv_prev = 0.0       # vrel(k-1) - vrel(k-2)
        self.saturated = False   # u was clipped in the last step
        self.r_saturated = False  # r was clipped in the last step
        self.reset_scheduler()

    def reset_scheduler(self) -> None:
        """Scheduler from scratch: strut active, no demand history, a switch allowed at once."""
        self.strut_active = True
        self.sched_share = 0.0
        self.sched_age = SCHED_AGE_MAX
        self.close_age = 0       # periods since the bypass was commanded shut
        self.settle_age = 0      # periods on the settling path since the (re)start
        self.x3_prev: float | None = None   # tyre deflection of the last scheduler period
        self.cue_rough = 0       # filtered |wheel innovation|, Q16.16 counts (ctl.c cue_rough)
        self.contact = False     # the last observation's innovation above sched_contact
        self.step_armed = False  # passive since a road step's trip, no re-contact yet
        self.step_window = False  # since a road step's trip, until active or step_zero_age: 0 V

    def _observe(self, x3: float, wheel_innov: int) -> bool:
        """The road-step detector (ctl_observe_tyre, ctl_observe_wheel): a pothole edge or a kerb.
        The tyre deflection moved more in one period than any ISO 8608 road moves it, or the
        wheel accelerometer reads the wheel falling free more than the estimate predicts on a road
        whose filtered |innovation| (before this period) is below the gate: a lone edge on a
        smooth road, not a rough road's lift-off."""
        step = self.x3_prev is not None and abs(x3 - self.x3_prev) > self.sched_step
        self.x3_prev = x3
        cue = (self.sched_wheel_innov > 0 and wheel_innov < -self.sched_wheel_innov
               and (self.sched_cue_rough == 0 or self.cue_rough < self.sched_cue_rough))
        self.contact = self.sched_contact > 0 and wheel_innov > self.sched_contact
        if self.sched_cue_rough:             # the gate's filter (none without a gate)
            a = min(abs(wheel_innov), 1 << 31)
            sh = self.sched_cue_shift
            self.cue_rough = self.cue_rough - (self.cue_rough >> sh) + (a >> sh)
        return step or cue

    def _schedule(self, r: float, vrel: float, step: bool) -> bool:
        """One scheduler period; returns True when the strut just went from passive to active."""
        demand = abs(vrel + self.sched_leak * r)    # piston + leakage flow, as piston velocity
        event = demand > self.sched_slow
        self.sched_share += self.sched_alpha * ((1.0 if event else 0.0) - self.sched_share)
        self.sched_age = min(self.sched_age + 1, SCHED_AGE_MAX)
        if self.strut_active:
            if step or demand > self.sched_fast or (self.sched_age >= self.sched_dwell
                                                    and self.sched_share > self.sched_off):
                self.strut_active = False
                self.sched_age = self.sched_step_age if step else 0
                self.step_armed = step
                self.step_window = step
        elif step:
            # passive for step_dwell after the last step (never shortening a longer dwell)
            self.sched_age = min(self.sched_age, self.sched_step_age)
        elif self.sched_age >= self.sched_dwell and self.sched_share < self.sched_on_share:
            self.strut_active = True
            self.sched_age = 0
            self.step_armed = False
            self.step_window = False
            return True
        if self.sched_age >= self.sched_step_zero_age:
            self.step_window = False     # the trip's window is over: the follow again
        if not self.strut_active and self.step_armed and self.contact:
            # the tyre back on the road: the window ends at most contact_dwell periods later
            self.sched_age = max(self.sched_age, self.sched_contact_age)
            self.step_armed = False
        return False
    def _restart(self, F: float, vrel: float, u_a: float) -> None:
        """The force loop's memory from the inputs, bumpless from u_a, the monitor's history
        restarted (tdc_restart in firmware/core/ctl.c)."""
        self.xm = F
        self.F_prev = F
        self.vrel_prev = vrel
        self.dv_prev = 0.0
        self.u_a = u_a
        self.du_prev = 0.0
        self.osc_share = 0.0
        self.pos_age = self.neg_age = AGE_MAX

    @property
    def detuned(self) -> bool:
        """The oscillation monitor has halved the feedback at least once."""
        return self.detune > 0

    def input_fault(self) -> None:
        """An input fault in this period (a lost sample, a rejected frame, a frame-rate event;
        ctl_input_fault in firmware/core/ctl.c): the monitor's trips within its memory after it
        are provisional."""
        self.clean_age = 0

    def set_applied(self, u_a: float) -> None:
        """The supervisor lowered the command (fail-safe ramp): the estimate must use what the
        valve actually got (contract step 5)."""
        self.u_a = float(u_a)

    def step(self, x_meas: Sequence[float] | np.ndarray, force_meas: float,
             wheel_innov: int = 0) -> tuple[float, float]:
        """One period; wheel_innov: the estimator's wheel-accel innovation (Q16.16 counts, the
        ECU's path; 0 on the full state, where the cue never fires)."""
        x = x_meas
        F = float(force_meas)
        vrel = float(x[1]) - float(x[3])
        if not self._started:           # initial state of the contract
            self._restart(F, vrel, 0.0)
            self._started = True
        # 1. LQR reference
        r_raw = -(self.K[0] * x[0] + self.K[1] * x[1] + self.K[2] * x[2] + self.K[3] * x[3])
        r = _sat(float(r_raw), self.F_lim)
        self.r_saturated = r != r_raw
        if self.mode == "tdc" and self.osc_max_level > 0 and self.clean_age < CLEAN_AGE_MAX:
            # the verdict needs clean inputs for the monitor's memory (its share keeps e^-4 of
            # what came before): a level learnt after an input fault is dropped after one
            self.clean_age += 1
            if self.clean_age == 4 * self.osc_memory + 1:   # the fault's own period counts 1
                self.detune = self.detune_kept
        if self.sched_on and self.mode == "tdc":
            step = self._observe(float(x[2]), int(wheel_innov))
            if self.settle_age < self.sched_settle:
                # the estimate settling after a (re)start: bypass open, valve at 0 V, no
                # scheduler history; the last settling period asks the bypass shut
                self.settle_age += 1
                self.strut_active = self.settle_age >= self.sched_settle
                self.close_age = 0
                self.saturated = False
                self._restart(F, vrel, 0.0)
                return r, 0.0
            if self._schedule(r, vrel, step):
                # passive -> active: bumpless from the voltage the valve has (the last follow);
                # the bypass shuts first
                self._restart(F, vrel, self.u_a)
                self.close_age = 0
        closing = self.strut_active and self.close_age < self.close_periods
        if closing:
            self.close_age += 1
        if not self.strut_active or closing:
            # bypass open (the passive path) or still shutting: the healthy valve follows the
            # piston's own flow (c/b vrel), so the bypass carries almost none and the strut is
            # nearly force-free; nothing is tracked, the loop's memory follows the measurements
            # (the loop then starts bumpless from the follow voltage); 0 V instead in a road
            # step's window (sched_step_zero_age), where the estimate's vrel is off by the edge
            u_ff = 0.0 if self.step_window else _sat(self.ol_piston * vrel, self.v_max)
            self.saturated = False
            self._restart(F, vrel, u_ff)
            return r, u_ff
        # 2. reference model
        dxm = self.km * (r - self.xm)
        # 3. error
        e = self.xm - F
        # 4. force loop
        dv = vrel - self.vrel_prev
        if self.mode == "tdc":
            feedback = (-self.phi_hat * (F - self.F_prev) + dxm + self.ke * e) / 2.0 ** self.detune
            # the change of the predicted velocity vrel + lead*dv over one period
            u = self.u_a + self.g * (feedback + self.cT * (dv + self.lead * (dv - self.dv_prev)))
        else:
            u = self.ol_gain * r + self.ol_piston * vrel
        # 5. saturation / anti-windup
        u_a = _sat(u, self.v_max)
        self.saturated = u_a != u
        if self.mode == "tdc" and self.osc_max_level > 0:
            self._monitor(u_a)
        # 6. state update
        self.xm += dxm
        self.F_prev = F
        self.vrel_prev = vrel
        self.dv_prev = dv
        self.u_a = u_a
        return r, u_a

    def _monitor(self, u_a: float) -> None:
        du = u_a - self.u_a
        thr = self.osc_thr
        event = (du > thr and self.du_prev < -thr) or (du < -thr and self.du_prev > thr)
        self.pos_age = min(self.pos_age + 1, AGE_MAX)
        self.neg_age = min(self.neg_age + 1, AGE_MAX)
        if u_a >= self.osc_swing:
            self.pos_age = 0
        elif u_a <= -self.osc_swing:
            self.neg_age = 0
        # both ends of the swing within the window: every period of a fast swing is an event
        event = event or (self.pos_age <= self.osc_window and self.neg_age <= self.osc_window)
        self.osc_share += self.osc_alpha * ((1.0 if event else 0.0) - self.osc_share)
        if self.osc_share > self.osc_trip:
            if self.detune < self.osc_max_level:
                self.detune += 1
                if self.clean_age > 4 * self.osc_memory:    # an actuator finding: kept
                    self.detune_kept = self.detune
            self.osc_share = 0.0
        self.du_prev = du


LAW_STATE = ("xm", "F_prev", "vrel_prev", "dv_prev", "u_a")   # the TDC loop's memory, in this order


def linear_law(config: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The TDC law of `config` as a discrete state space, read off GoldenController.step itself
    (no second copy of the law): s(k+1) = Ac s(k) + Bc y(k), u(k) = Cc s(k) + Dc y(k), with
    s = LAW_STATE and y = [x1..x4, F] the measurements. Small signal: no saturation, the
    scheduler and the oscillation monitor off (the law is then linear, so one probe per column
    is exact)."""
    cfg = dict(config, mode="tdc", sched_enabled=False, bypass_close_periods=0, osc_max_level=0,
               v_max_V=math.inf, force_limit_N=math.inf)
    n_s, n_y = len(LAW_STATE), 5
    cols = []
    for j in range(n_s + n_y):
        z = np.zeros(n_s + n_y)
        z[j] = 1.0
        ctl = GoldenController(cfg)
        ctl._started = True
        for name, v in zip(LAW_STATE, z[:n_s]):
            setattr(ctl, name, float(v))
        _, u = ctl.step(z[n_s:n_s + 4], z[n_s + 4])
        cols.append(np.array([getattr(ctl, name) for name in LAW_STATE] + [u]))
    M = np.array(cols).T                          # rows: s(k+1), u(k); columns: s(k), y(k)
    return M[:n_s, :n_s], M[:n_s, n_s:], M[n_s:, :n_s], M[n_s:, n_s:]


def error_recursion_roots(kappa: float, phi: float, T_over_tau_e: float, phi_hat: float = 1.0) -> np.ndarray:
    """Roots of z^2 - (1+phi-kappa*phi_hat-kappa*T/tau_e) z + (phi-kappa*phi_hat)
    (docs/control-law.md; phi_hat = 1 is the integrating-actuator law)."""
    a1 = -(1.0 + phi - kappa * phi_hat - kappa * T_over_tau_e)
    a0 = phi - kappa * phi_hat
    return np.roots([1.0, a1, a0])


def jury_stable(kappa: float, phi: float, T_over_tau_e: float, phi_hat: float = 1.0) -> bool:
    """Jury's test of docs/control-law.md for the error recursion above."""
    return ((0.0 < kappa < 2.0 * (1.0 + phi) / (2.0 * phi_hat + T_over_tau_e))
            and abs(phi - kappa * phi_hat) < 1.0)


def nyquist_share(sig: npt.ArrayLike) -> float:
    """Share of a signal's variance at the Nyquist rate (for the oscillation test)."""
    s = np.asarray(sig, float)
    alt = s * np.where(np.arange(len(s)) % 2 == 0, 1.0, -1.0)
    return float(abs(alt.mean()) ** 2 / max(np.mean(s ** 2), 1e-300)) if len(s) else math.nan
