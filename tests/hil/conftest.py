"""HIL tests: need a vcan interface. `make test-hil` runs them through scripts/vm_run.sh, which
boots the microVM once for the whole session where the host kernel has no vcan. Each drive runs
once per session (session fixtures) and every test reads its report."""
import json
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import scenarios  # noqa: E402
from plant_sim.sim import scorecard  # noqa: E402

IFACE = os.environ.get("HIL_IFACE", "vcan0")
PARAMS = os.environ.get("PARAMS", "seed")


def _vcan():
    from plant_sim.hil.rig import iface_up
    return iface_up(IFACE)


needs_vcan = pytest.mark.skipif(not _vcan(), reason=f"no {IFACE} here: run `make test-hil` "
                                "(boots the microVM when the kernel has no vcan)")


def vecu_path(params=None):
    """The virtual ECU of a parameter set (one binary per set: its ctl_config.h is compiled in).
    HIL_VECU names the $PARAMS one; others are build/hil/bin/<set>/vecu (make test-hil builds them)."""
    params = params or PARAMS
    p = (os.environ.get("HIL_VECU") if params == PARAMS else None) \
        or str(ROOT / "build" / "hil" / "bin" / params / "vecu")
    if not Path(p).exists():
        pytest.skip(f"virtual ECU {p} not built (make hil-vecu PARAMS={params})")
    return p


def _drive(name, params=None, road=scenarios.ROAD, **kw):
    from plant_sim.hil import rig
    params = params or PARAMS
    rig.run(params=params, road=road, vecu=vecu_path(params), name=name, analysis=False,
            progress_s=1.0, **kw)
    return rig.analyse_dir(ROOT / "build" / "hil" / name, plots=False, offline=True)


@pytest.fixture(scope="session")
def drive():
    if not _vcan():
        pytest.skip("no vcan")
    return _drive("test-drive", duration=scenarios.DRIVE_S)


@pytest.fixture(scope="session")
def make_hil_drive():
    """What `make hil` drives: its road (rig.DEFAULT_ROAD, 10 s) on $PARAMS."""
    if not _vcan():
        pytest.skip("no vcan")
    from plant_sim.hil import rig
    return _drive("test-make-hil", road=rig.DEFAULT_ROAD)


@pytest.fixture(scope="session")
def fault_drive():
    if not _vcan():
        pytest.skip("no vcan")
    return _drive("test-faults", duration=scenarios.FAULT_DRIVE_S, faults=scenarios.FAULTS)


@pytest.fixture(scope="session")
def authority_drive():
    """The same road on the `authority` set (an actuator with the authority for the LQR demand,
    docs/actuator-authority.md): issue 4's Ride target."""
    if not _vcan():
        pytest.skip("no vcan")
    return _drive("test-authority", params=scenarios.AUTHORITY_PARAMS, duration=scenarios.AUTHORITY_DRIVE_S)


@pytest.fixture(scope="session")
def open_loop_drive():
    """TDC OFF (vecu --mode open_loop) on $PARAMS, same road: the comparison issue 4 asks for."""
    if not _vcan():
        pytest.skip("no vcan")
    return _drive("test-open-loop", duration=scenarios.OPEN_LOOP_DRIVE_S, mode="open_loop")


@pytest.fixture(scope="session")
def actuator_drive():
    """$PARAMS with its actuator's leakage cut to a tenth mid-drive (scenarios.ACTUATOR_FAULT)."""
    if not _vcan():
        pytest.skip("no vcan")
    return _drive("test-actuator", duration=scenarios.ACTUATOR_DRIVE_S, faults=[scenarios.ACTUATOR_FAULT])


@pytest.fixture(scope="session")
def strut_fault_drive():
    """$PARAMS with each strut-sensor fault of scenarios.STRUT_FAULTS (a kill_ecu after each)."""
    if not _vcan():
        pytest.skip("no vcan")
    return _drive("test-strut-faults", road=scenarios.STRUT_ROAD, duration=scenarios.STRUT_DRIVE_S,
                  faults=scenarios.STRUT_FAULTS)


def tracking_line(r) -> str:
    """A drive's figures, ride first: the scorecard's outcome (plant_sim.sim.scorecard), accel vs
    passive and the share of the ideal LQR's reduction kept, then force tracking from the first
    ACTIVE step as error where reachable / share unreachable / unclipped, and saturation."""
    cmp_ = r["hil"]["offline_comparison"]
    ft = cmp_.get("force_tracking_from_active_hil", {})
    h = r["runs"]["hil"]
    ret = r.get("accel_reduction_retained", {})
    rel = r.get("relative_to_passive", {}).get("hil", {})
    card = r.get("scorecard", {}).get("outcome", {})
    def pct(v):
        return "n/a" if v is None else f"{100 * v:.1f} %"
    def num(v):
        return "n/a" if v is None else f"{v:.1f} N"
    return (f"{r['params']} {r['loop_mode']}: ride {scorecard.verdict_word(card or None)}, accel vs passive "
            f"{pct(rel.get('rms_sprung_accel'))}, tyre {pct(rel.get('rms_tire_deflection'))}, reduction retained "
            f"{pct(ret.get('hil'))} of the ideal LQR's (offline {pct(ret.get(r['loop_mode'] + '_offline'))}); "
            f"tracking where reachable {num(ft.get('rms_force_error_reachable'))} "
            f"({pct(ft.get('rms_force_error_reachable_rel'))}; offline "
            f"{pct(cmp_.get('force_error_reachable_rel_from_active_offline'))}), unreachable "
            f"{pct(ft.get('reference_unreachable_share'))} of periods, unclipped {num(ft.get('rms_force_error_unclipped'))}, "
            f"saturation {pct(h.get('saturation_share'))}")


def pytest_terminal_summary(terminalreporter):
    """Print the HIL figures at the end of the session (wall times, bus load, fault timings)."""
    for name in ("test-make-hil", "test-drive", "test-authority", "test-open-loop", "test-faults"):
        f = ROOT / "build" / "hil" / name / "metrics.json"
        if not f.exists():
            continue
        r = json.loads(f.read_text())
        t = r["hil"]["timing"]
        terminalreporter.write_line(
            f"HIL {name}: {t['sim_s']:.1f} s simulated in {t['node_wall_s']:.1f} s wall "
            f"({t['speed_vs_real_time']:.3f}x real time{', microVM' if t.get('in_vm') else ''}), "
            f"bus load {r['hil']['bus'].get('bus_load_pct_sim_time', r['hil']['bus']['bus_load_pct']):.1f} % (1 Mbit/s, worst-case stuffing, per simulated time)")
        if not r["hil"]["faults"] and r["hil"]["offline_comparison"]:
            terminalreporter.write_line("  " + tracking_line(r))
        for fr in r["hil"]["faults"]:
            terminalreporter.write_line(
                f"  {fr['kind']:<8} {fr['target']:<8} detect {fr.get('detect_ms')} ms, "
                f"0 V {fr.get('zero_v_ms')} ms, recover {fr.get('recover_ms')} ms: "
                f"{'ok' if fr['ok'] else 'FAIL'}")
