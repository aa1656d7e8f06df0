"""Shared by the hand-built controller configs of test_golden.py and test_design.py."""

# The bare law: the oscillation monitor's keys with the monitor off (its tests: test_golden.py)
# and the piston term as a plain difference (no velocity lead).
BARE_LAW = dict(osc_du_thr_V=0.2, osc_swing=0.8, osc_trip=0.4, osc_window=8, osc_shift=5, osc_max_level=0,
                piston_lead=0.0)
