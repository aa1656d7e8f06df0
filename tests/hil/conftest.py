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

IFACE = os.environ.get("HIL_IFACE", "vcan0")
PARAMS = os.environ.get("PARAMS", "seed")


def _vcan():
    from plant_sim.rig import iface_up
    return iface_up(IFACE)


needs_vcan = pytest.mark.skipif(not _vcan(), reason=f"no {IFACE} here: run `make test-hil` "
                                "(boots the microVM when the kernel has no vcan)")


def vecu_path():
    p = os.environ.get("HIL_VECU") or str(ROOT / "build" / "hil" / "bin" / PARAMS / "vecu")
    if not Path(p).exists():
        pytest.skip(f"virtual ECU {p} not built (make hil-vecu)")
    return p


def _drive(name, **kw):
    from plant_sim import rig
    rig.run(params=PARAMS, road=scenarios.ROAD, vecu=vecu_path(), name=name, analysis=False,
            progress_s=1.0, **kw)
    return rig.analyse_dir(ROOT / "build" / "hil" / name, plots=False, offline=True)


@pytest.fixture(scope="session")
def drive():
    if not _vcan():
        pytest.skip("no vcan")
    return _drive("test-drive", duration=scenarios.DRIVE_S)


@pytest.fixture(scope="session")
def fault_drive():
    if not _vcan():
        pytest.skip("no vcan")
    return _drive("test-faults", duration=scenarios.FAULT_DRIVE_S, faults=scenarios.FAULTS)


def pytest_terminal_summary(terminalreporter):
    """Print the HIL figures at the end of the session (wall times, bus load, fault timings)."""
    for name in ("test-drive", "test-faults"):
        f = ROOT / "build" / "hil" / name / "metrics.json"
        if not f.exists():
            continue
        r = json.loads(f.read_text())
        t = r["hil"]["timing"]
        terminalreporter.write_line(
            f"HIL {name}: {t['sim_s']:.1f} s simulated in {t['node_wall_s']:.1f} s wall "
            f"({t['speed_vs_real_time']:.3f}x real time{', microVM' if t.get('in_vm') else ''}), "
            f"bus load {r['hil']['bus'].get('bus_load_pct_sim_time', r['hil']['bus']['bus_load_pct']):.1f} % (1 Mbit/s, worst-case stuffing, per simulated time)")
        for fr in r["hil"]["faults"]:
            terminalreporter.write_line(
                f"  {fr['kind']:<8} {fr['target']:<8} detect {fr.get('detect_ms')} ms, "
                f"0 V {fr.get('zero_v_ms')} ms, recover {fr.get('recover_ms')} ms: "
                f"{'ok' if fr['ok'] else 'FAIL'}")
