"""Scenarios of the HIL tests (tests/hil) and of `make hil-faults`: one clean drive and one drive
with every fault kind, spaced so each fault's detection, fail-safe and recovery fit before the
next one starts (ramp <= 50 ms, qualification 20 ms)."""

# Class B at 10 m/s, road seed 1: a road on which every set's ride scheduler keeps the strut
# active (scripts/ride_matrix.py: active share 0.98-1.00), so the force loop, the monitor and the
# faults out of ACTIVE are what these drives exercise. On `make hil`'s class C at 20 m/s the seed
# and low_leak struts ride the passive path (their valve cannot pass the piston's flow there).
ROAD = "iso8608:B:10:10:1"
DRIVE_S = 5.0                  # clean lockstep drive (issue: >= 5 s)
FAULT_DRIVE_S = 5.2
AUTHORITY_PARAMS = "authority"  # the set whose actuator has the authority for the LQR demand
AUTHORITY_DRIVE_S = 5.0        # same road and sensor seed, issue 4's Ride target
OPEN_LOOP_DRIVE_S = 5.0        # TDC OFF on $PARAMS, same road (issue 4: report beside TDC)

FAULTS = [
    dict(kind="drop", start=0.50, end=0.60, target="chassis", every=2),   # every 2nd frame lost
    dict(kind="burst", start=1.00, end=1.05, target="both"),              # 50 ms of total loss
    dict(kind="crc", start=1.50, end=1.55, target="chassis"),
    dict(kind="freeze", start=2.00, end=2.05, target="actuator"),
    dict(kind="range", start=2.50, end=2.55, target="chassis"),
    dict(kind="sensor", start=3.00, end=3.10, target="chassis"),
    dict(kind="sensor", start=3.40, end=3.50, target="actuator"),
    dict(kind="dlc", start=3.80, end=3.85, target="actuator"),
    dict(kind="babble", start=4.10, end=4.30, id="050", gap_ms=0.2),
    dict(kind="kill_ecu", start=4.50, end=4.70),
]

# The actuator the design did not cover: seed's leakage x0.1 makes its one-period gain ~8x the
# design's (kappa ~ 8.6, beyond the bound 2), from 1 s to the end of a 3 s drive.
ACTUATOR_DRIVE_S = 3.0
ACTUATOR_FAULT = dict(kind="actuator", start=1.0, end=ACTUATOR_DRIVE_S, leakage=0.1)

# The safe state on the sets where it matters (issue 11): a closed servo valve locks low_leak's
# stiff strut; on authority the active car is far from the passive one. One drive per set with a
# sustained fault of each side: the ECU's own safe state (chassis sensor fault bit: DEGRADED at
# once, ramp, FAILSAFE for the rest of the 1.5 s) and the plant's (ECU process killed: no command
# at all for 0.8 s). Each must reach the safe state within the campaign's bounds, the trace must
# show CMD_StrutActive going to 0, and the ride over the safe-state window must be within 10 % of
# the passive car's (plant_sim.hil.rig.safe_state_ride).
SAFE_STATE_SETS = ("low_leak", "authority")
SAFE_STATE_DRIVE_S = 4.2
SAFE_STATE_FAULTS = [
    dict(kind="sensor", start=1.0, end=2.5, target="chassis"),
    dict(kind="kill_ecu", start=3.0, end=3.8),
]

# The real-time check (tests/hil/test_realtime.py, issue 16): a clean lockstep recording on ROAD
# replayed at 1 kHz by the C frame source into the real-time ECU, 10 s nominal; then short replays
# with the source perturbed (ms of the recording's time): stopped, held below and above the RX
# timeout (3.5 ms), and 25 % fast; and the ECU itself stopped (SIGSTOP) for 20 ms.
RT_RECORD_S = 10.0
RT_PERTURB_S = 1.0
RT_PERTURBATIONS = {
    "stop": dict(stop_at_ms=600.0),
    "gap_2ms": dict(gaps=((500.0, 2.0),)),
    "gap_20ms": dict(gaps=((500.0, 20.0),)),
    "fast_25pct": dict(speed=1.25),
    "ecu_paused_20ms": dict(ecu_pause=(500.0, 20.0)),    # the ECU not scheduled: STEP_LATE
}

# The attacks of issue 14 (tests/hil/test_attacks.py), one lockstep drive: each spaced so that its
# detection, safe state and recovery (the E2E shares clear in <= 206 ms, plant_sim.hil.rig
# BOUND_E2E_*) fit before the next. The escalating ones (+2/+3 counters, 2 of 3 lost, 1/3 rate)
# last 300 ms: ERROR within 40-119 samples, then the 50 ms ramp. The tick attacks come last: a
# restarted tick index stays restarted.
ATTACK_DRIVE_S = 5.9
ATTACKS = [
    dict(kind="masquerade", start=0.30, end=0.40, target="chassis"),
    dict(kind="counter_jump", start=0.60, end=0.80, target="chassis"),
    dict(kind="counter_skip", start=1.00, end=1.30, target="chassis", step=2),
    dict(kind="counter_skip", start=1.70, end=2.00, target="actuator", step=3),
    dict(kind="sparse", start=2.40, end=2.70, target="chassis", every=3),
    dict(kind="slow", start=3.10, end=3.40, target="actuator", every=3),
    dict(kind="replay", start=3.80, end=3.90, target="chassis", lag=16),
    dict(kind="masquerade_lead", start=4.10, end=4.20, target="chassis", lead=1),
    dict(kind="cmd_flood", start=4.40, end=4.50, gap_ms=0.5),
    # a forged tick every 0.2 ms of wall time (cangen's default, 5 kHz: 37.5 % of the 1 Mbit/s bus
    # with RIG_Tick's 75 bits, within the 53.6 % the rig's traffic leaves free). Until 2026-12-18
    # this ran at 5 ms: at 1 ms the niced lockstep ECU built a queue of forged ticks it answered
    # for 0.2-0.4 s after the flood (VM runs 3 and 4) and the plant node took those answers for
    # its own; vecu now steps once per drain of queued ticks (ticks_coalesced)
    dict(kind="tick_flood", start=4.70, end=4.80, gap_ms=0.2),
    # a sender without the key in the genuine PLANT_Chassis' place (the E2E stream perfect: only
    # the aggregated MAC tells), five whole windows; then a replayed PLANT_Auth after each genuine
    # one (rejected by freshness)
    dict(kind="impersonate", start=5.00, end=5.10, target="chassis"),
    dict(kind="auth_replay", start=5.30, end=5.40),
    dict(kind="tick_restart", start=5.60, end=5.61),
]

# The strut-sensor faults of issue 17 (tests/hil/test_strut_faults.py), one lockstep drive on
# $PARAMS: the plant node's StrutSensors inject them (plant_sim.hil.strut_faults); the ECU's
# sensor monitor must detect each on its channel, for its reason (ST_SensMon), within the
# supervisor's bounds with the monitor's latency (plant_sim.hil.rig EXPECT). The verdict is
# latched until the ECU restarts, so a kill_ecu (SIGKILL, restart at its end) follows every one.
# The body accelerometer's drift first: its latency bound assumes the estimator has tracked the
# part's rated bias (2.42 s time constant from the ECU's start), and its window outlasts its bound
# (2.75 s). The chamber pressures after the other faults: stuck, dropout (reads 0: its low rail),
# the high rail, and a drift of one transducer at 1 bar/s (10 x rated per s: the pair's sum leaves
# Ps +- 0.3 bar, bound 1.70 s, within the campaign's drift bound; at the rated 0.1 bar/s it would
# take 8 s). The wheel accelerometer's drift last, 4 s (1.65 x the bias time constant) after the
# ECU's restart, so its bias estimate has tracked the rated bias as the bound assumes.
STRUT_ROAD = "iso8608:B:10:26:1"   # ROAD's class, speed and seed, 26 s long
STRUT_DRIVE_S = 24.6
_STRUT_SEQ = [
    dict(kind="strut_drift", start=4.0, end=7.2, channel="body_accel"),       # 1 x rated per s
    dict(kind="strut_stuck", start=7.8, end=8.0, channel="body_accel"),
    dict(kind="strut_stuck", start=8.6, end=8.8, channel="wheel_accel"),
    dict(kind="strut_dropout", start=9.4, end=9.6, channel="height"),          # the all-zero word
    dict(kind="strut_saturated", start=10.2, end=10.4, channel="wheel_accel"),  # the high rail
    dict(kind="strut_dropout", start=11.0, end=11.2, channel="body_accel", value=-29.4),  # low rail
    dict(kind="strut_saturated", start=11.8, end=12.0, channel="height", value=-1.0),     # low rail
    dict(kind="strut_stuck", start=12.6, end=12.8, channel="pressure_a"),
    dict(kind="strut_dropout", start=13.4, end=13.6, channel="pressure_b"),      # 0 Pa: the low rail
    dict(kind="strut_saturated", start=14.2, end=14.4, channel="pressure_a"),   # 350 bar
    dict(kind="strut_drift", start=15.0, end=17.0, channel="pressure_b", rate=1.0e5),   # 1 bar/s
    dict(kind="strut_drift", start=21.2, end=24.4, channel="wheel_accel"),     # 1 x rated per s
]
STRUT_FAULTS = []
for _f in _STRUT_SEQ:
    STRUT_FAULTS.append(_f)
    if _f is not _STRUT_SEQ[-1]:     # restart the ECU 0.1 s after the fault ends: the latch cleared
        STRUT_FAULTS.append(dict(kind="kill_ecu", start=round(_f["end"] + 0.1, 3), end=round(_f["end"] + 0.2, 3)))

ALL_FAULTS_SPEC = __import__("json").dumps(FAULTS)

if __name__ == "__main__":
    print(ALL_FAULTS_SPEC)
