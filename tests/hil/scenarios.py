"""Scenarios of the HIL tests (tests/hil) and of `make hil-faults`: one clean drive and one drive
with every fault kind, spaced so each fault's detection, fail-safe and recovery fit before the
next one starts (ramp <= 50 ms, qualification 20 ms)."""

ROAD = "iso8608:C:20:10:1"     # class C, 20 m/s, road seed 1: the road of `make sim`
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

ALL_FAULTS_SPEC = __import__("json").dumps(FAULTS)

if __name__ == "__main__":
    print(ALL_FAULTS_SPEC)
