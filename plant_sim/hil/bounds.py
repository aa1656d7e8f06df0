"""The HIL fault campaign's time bounds (ms of simulated time), derived from their owners: the DBC's
cycle times (bus), plant_sim/control/tuning/supervisor.toml (the core's timeout, E2E policy,
qualification and fail-safe ramp), controller.toml's [monitor] (the oscillation monitor) and the
parameter sets' valve limit. Each bound is the core's worst case plus the step that reports it.
"""
from __future__ import annotations

import math

from plant_sim.control import supervisor
from plant_sim.control.design import load_controller
from plant_sim.dbcfile import load_dbc
from plant_sim.physics.params import load_params, param_sets

_DB = load_dbc()
_SUP = supervisor.load()
_MON = load_controller()


class BoundsError(ValueError):
    """A message the bounds need has no GenMsgCycleTime in the DBC."""


def _cycle_ms(message: str) -> int:
    ms = _DB.get_message_by_name(message).cycle_time
    if not ms:
        raise BoundsError(f"{message}: no GenMsgCycleTime in the DBC")
    return int(ms)


STEP_MS = _cycle_ms("ECU_ValveCmd")            # one ECU period (the command is sent every step)
STATUS_MS = _cycle_ms("ECU_Status")            # a flag is seen in the next ECU_Status
TIMEOUT_MS = max(_SUP.rx.timeout_us(_cycle_ms(m)) for m in ("PLANT_Chassis", "PLANT_Actuator")) / 1000.0
QUAL_MS = _SUP.qual_s * 1000.0
V_MAX_V = max(load_params(s).actuator.v_max for s in param_sets())
RAMP_MS = math.ceil(V_MAX_V / (_SUP.ramp_V_per_s * STEP_MS / 1000.0)) * STEP_MS

BOUND_DETECT_MS = TIMEOUT_MS + STEP_MS + STATUS_MS + STEP_MS     # flag visible in an ECU_Status
BOUND_ZERO_V_MS = TIMEOUT_MS + STEP_MS + RAMP_MS + STEP_MS       # valve at 0 V
BOUND_RECOVER_MS = QUAL_MS + STEP_MS + STATUS_MS + STEP_MS       # ACTIVE again after the fault clears
# Strut passive (CMD_StrutActive = 0, bypass open) in an ECU_ValveCmd: the supervisor opens the
# bypass on the step it leaves ACTIVE (timeout + 1 step), seen in that step's command.
BOUND_PASSIVE_MS = TIMEOUT_MS + STEP_MS + STEP_MS


def _filter_steps(alpha: float, start: float, target: float, level: float) -> int:
    """Samples for a first-order share filter (share += alpha (event - share)) to cross `level`
    from `start` toward `target`."""
    return math.ceil(math.log((target - level) / (target - start)) / math.log(1.0 - alpha))


# Monitor: an oscillation event needs two successive voltage increments (3 periods), then its share
# (filter 2^-osc_shift, every period an event) passes osc_trip, then the next ECU_Status.
OSC_EVENT_PERIODS = 3
BOUND_DETUNE_MS = (OSC_EVENT_PERIODS + _filter_steps(2.0 ** -_MON["osc_shift"], 0.0, 1.0, _MON["osc_trip"])) \
    * STEP_MS + STATUS_MS + STEP_MS

# E2E escalation (firmware/core/rx.c, docs/firmware-core.md "E2E policy"): a sequence conflict sets
# the wrong-counter tally to its trip; VALID again after that many accepted frames, then the
# qualification. The lost-sample and frame-rate shares trip above share_trip for a sustained loss of
# 50 % (the slowest loss the policy must catch), and clear below share_clear from at most 1.0.
E2E_TALLY_TRIP = _SUP.rx.tally_trip
SUSTAINED_LOSS = 0.5
_ALPHA = 2.0 ** -_SUP.rx.share_shift
E2E_SHARE_MS = max(_filter_steps(_ALPHA, 0.0, SUSTAINED_LOSS, _SUP.rx.share_trip),
                   _filter_steps(_ALPHA, 1.0, 0.0, _SUP.rx.share_clear)) * STEP_MS
BOUND_E2E_TALLY_RECOVER_MS = E2E_TALLY_TRIP * STEP_MS + BOUND_RECOVER_MS
BOUND_E2E_SHARE_MS = E2E_SHARE_MS + STEP_MS + STATUS_MS + STEP_MS
BOUND_E2E_SHARE_ZERO_V_MS = E2E_SHARE_MS + BOUND_ZERO_V_MS - TIMEOUT_MS
BOUND_E2E_SHARE_RECOVER_MS = E2E_SHARE_MS + BOUND_RECOVER_MS
BOUND_E2E_SHARE_PASSIVE_MS = E2E_SHARE_MS + BOUND_PASSIVE_MS - TIMEOUT_MS

# The aggregated MAC (firmware/core/auth.h, docs/firmware-core.md "SecOC"): a window of forged
# frames fails at its PLANT_Auth, at most one window after the attack's first frame, and the step
# after it leaves ACTIVE (strut passive; its ECU_Status and the ramp follow as for any fault). The
# window holding the attack's end fails too; the next verifies, then the qualification.
AUTH_WINDOW_MS = _cycle_ms("PLANT_Auth")
BOUND_AUTH_DETECT_MS = AUTH_WINDOW_MS + STEP_MS + STATUS_MS + STEP_MS
BOUND_AUTH_PASSIVE_MS = AUTH_WINDOW_MS + STEP_MS + STEP_MS
BOUND_AUTH_ZERO_V_MS = AUTH_WINDOW_MS + STEP_MS + RAMP_MS + STEP_MS
BOUND_AUTH_RECOVER_MS = 2 * AUTH_WINDOW_MS + BOUND_RECOVER_MS
