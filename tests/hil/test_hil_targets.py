"""The force-tracking and ride targets (plant_sim/hil/targets.toml), checked on the real bus (lockstep HIL, class C road,
20 m/s, 5 s, make sim's road and sensor seed):

  - Force tracking (issue 11's form): RMS of F(k+1) - r(k) over the periods where r(k) was
    reachable <= 10 % of the RMS of r(k) there (reachable: what the actuator can deliver over the
    period from F(k) and the piston velocity, plant_sim.sim.metrics.reachable_force; the clipped
    error is no longer the target), on $PARAMS (seed) and on `authority`. Measured from the
    ECU's first ACTIVE step: before it the supervisor is in INIT (20 ms qualification at 0 V,
    r = 0), the valve is not being controlled, so F(k+1) - clip(0) is the passive damper's force,
    not a tracking error of the law (the offline golden model has no INIT and controls at once).
    Beside it the error against the undelayed, unclipped reference is reported (metrics.json
    hil.offline_comparison.force_tracking_from_active_hil), and the saturation share.
  - Ride: on `authority` (docs/actuator-authority.md: its actuator has the authority for the LQR
    demand) the HIL loop keeps >= 90 % of the ideal-force LQR's RMS sprung-acceleration reduction
    vs passive (the offline lqr_ideal run on the same road and sensor seed).
  - TDC OFF (vecu --mode open_loop, a static inverse that compensates the piston velocity with
    c/b V per m/s): same road on $PARAMS; it tracks worse than the TDC loop.
"""
import pytest

from conftest import needs_vcan, tracking_line

from plant_sim.hil.targets import TARGETS

pytestmark = needs_vcan

TRACKING_MAX = TARGETS.tracking_reachable_rel_max
RETAINED_MIN = TARGETS.ride_retained_min


def _tracking(rep):
    return rep["hil"]["offline_comparison"]["force_tracking_from_active_hil"]["rms_force_error_reachable_rel"]


def _clean_run(rep):
    assert rep["hil"]["consistency"]["all_ok"]
    c = rep["hil"]["node"]
    assert c["silent_steps"] == 0 and c["rx_cmd"] == c["samples"]
    ecu = rep["hil"]["ecu"][0]
    assert ecu["final_state"] == "ACTIVE" and ecu["state_changes"] == 1


ACTIVATION_TRANSIENT = pytest.mark.xfail(strict=True, reason="NOT met: seed's error where reachable from the first ACTIVE step is 28.5 % on the tests' class B road at 10 m/s (offline 26.9 %) since the ECU closes on its estimate with the force from the chamber pressures: the transducers' 13.6 N RMS noise (the old force channel had 2 N) is fed back by the TDC loop. On the full-state bus it was 10.4 % (offline 7.9 %), the 10 periods of the activation hold counting in it")
# Since issue 17's phase 2b (the ECU on its estimate, the force from the two chamber pressures),
# measured in the VM run of 2026-12-17 (fresh clone at bed02a9):
PRESSURE_NOISE = pytest.mark.xfail(strict=True, reason="NOT met on the estimate: authority's error where reachable is 10.5 % (offline 6.7 %; 8.2 % on the full-state bus): the pressure transducers' noise in the measured force the TDC loop feeds back")


@ACTIVATION_TRANSIENT
def test_seed_force_tracking_within_target(drive):
    print("\n  " + tracking_line(drive))
    assert _tracking(drive) <= TRACKING_MAX


def test_authority_drive_clean_and_reproduces_offline(authority_drive):
    print("\n  " + tracking_line(authority_drive))
    _clean_run(authority_drive)
    cmp_ = authority_drive["hil"]["offline_comparison"]
    assert abs(cmp_["accel_rms_rel_diff"]) <= TARGETS.offline_accel_rms_rel_diff_max
    assert cmp_["accel_error_rms_rel"] <= TARGETS.offline_accel_error_rms_rel_max


@PRESSURE_NOISE
def test_authority_force_tracking_within_target(authority_drive):
    assert _tracking(authority_drive) <= TRACKING_MAX


def test_authority_keeps_ideal_lqr_reduction(authority_drive):
    ret = authority_drive["accel_reduction_retained"]
    assert ret["hil"] >= RETAINED_MIN, ret


def test_open_loop_tracks_worse_than_tdc(drive, open_loop_drive):
    print("\n  " + tracking_line(open_loop_drive))
    _clean_run(open_loop_drive)
    assert _tracking(open_loop_drive) > _tracking(drive)
