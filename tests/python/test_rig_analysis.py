"""The rig's host-side analysis (plant_sim.hil.rig.analyse_dir: what `make hil` runs after the
microVM) on a lockstep run recorded here without vcan: the plant node over python-can's `virtual`
interface with the rig's MAC key, the fixed-point core as the ECU (test_node_secoc's port, the
aggregated MAC as vecu --auth-key runs it), and a third bus recording
every frame as candump -L. Checks the run directory a user gets: trace exports (ASC, BLF, the
simulated-time copy), all 0644, the consistency check, metrics and the zoomed figure."""
from __future__ import annotations

import json
import os
import stat
import threading
import time
from pathlib import Path

import can
import numpy as np
import pytest

from plant_sim.bus import trace
from plant_sim.control.fxcore import FxCore
from plant_sim.hil import node as nodemod
from plant_sim.hil import rig
from plant_sim.physics import roads

from test_node_secoc import KEY, AuthPort

STEPS = 300
ROAD = "iso8608:C:20:1:1"


class Recorder(threading.Thread):
    """candump -L of a python-can bus, as the rig's candump writes trace.log."""

    def __init__(self, bus: can.BusABC) -> None:
        super().__init__(daemon=True)
        self.bus, self.lines = bus, []
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set() or self.bus.recv(0.0) is not None:
            msg = self.bus.recv(0.02)
            if msg is not None:
                self.lines.append(trace.candump_line(msg))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("hil-run")
    channel = f"rig-analysis-{os.getpid()}"
    ecu_bus = can.Bus(interface="virtual", channel=channel)
    rec_bus = can.Bus(interface="virtual", channel=channel)
    port, recorder = AuthPort(ecu_bus, FxCore("seed", mode="tdc")), Recorder(rec_bus)
    node = nodemod.PlantNode("seed", roads.from_spec(ROAD), channel=channel, interface="virtual",
                             log=lambda s: None, progress_s=0.0, auth_key=KEY)
    port.start()
    recorder.start()
    try:
        res = node.run(duration=STEPS / 1000)
    finally:
        time.sleep(0.1)
        port.stop.set()
        recorder.stop.set()
        port.join(5.0)
        recorder.join(5.0)
        ecu_bus.shutdown()
        rec_bus.shutdown()
    (out / "trace.log").write_text("\n".join(recorder.lines) + "\n")
    os.chmod(out / "trace.log", 0o600)             # as mkstemp leaves it in the microVM
    np.savez_compressed(out / "plant.npz", **res["rec"])
    n_status = STEPS // 10
    (out / "ecu.json").write_text(json.dumps(dict(tx_frames=port.steps + n_status + port.auth_sent,
                                                  tx_status=n_status, auth_sent=port.auth_sent,
                                                  tx_errors=0, rxq_ovfl_drops=0)))
    scenario = dict(params="seed", road=ROAD, n=STEPS, faults=[], realtime=False, mode="tdc",
                    iface=channel, vecu="fxcore", sensor_seed=7, run_wall_s=res["counters"]["wall_s"],
                    trace_drain_s=0.0, ecu_exit=0, cpu_ms_per_step={}, in_vm=False)
    (out / "node.json").write_text(json.dumps(dict(counters=res["counters"], events=res["events"],
                                                   rig_events=[], faults=[], scenario=scenario),
                                              default=float))
    return out


@pytest.fixture(scope="module")
def report(run_dir: Path) -> dict:
    return rig.analyse_dir(run_dir, plots=True, offline=True)


def test_every_trace_file_is_written_and_readable_by_others(run_dir: Path, report: dict) -> None:
    for name in ("trace.log",) + trace.EXPORTS:
        assert stat.S_IMODE((run_dir / name).stat().st_mode) == 0o644, name
        assert len(trace.read(run_dir / name).frames) == report["hil"]["trace"]["frames"], name


def test_the_simulated_time_copy_carries_the_dbc_bus(run_dir: Path, report: dict) -> None:
    sim = trace.summary(run_dir / "trace_sim.log")
    nominal = 100.0 * trace.nominal_bits_per_s() / trace.BITRATE
    assert sim["cmd_period_us_mean"] == pytest.approx(1000.0, abs=1.0)
    assert sim["bus_load_pct_sim_time"] == pytest.approx(nominal, abs=1e-9)
    assert report["hil"]["bus"]["bus_load_pct_sim_time"] == pytest.approx(nominal, abs=1e-9)


def test_consistency_metrics_and_figures(run_dir: Path, report: dict) -> None:
    assert report["hil"]["consistency"]["all_ok"], report["hil"]["consistency"]
    assert report["runs"]["hil"]["rms_sprung_accel"] > 0
    assert (run_dir / "metrics.json").exists()
    for png in ("time_traces.png", "time_traces_zoom.png", "force_tracking.png"):
        assert (run_dir / png).stat().st_size > 10_000, png


def test_the_ride_card_judges_the_drives_road(report: dict) -> None:
    """The card rig.analyse builds gets the drive's road, as make sim's does: C 20 is on seed's
    passive list, so the passive-road checks are applied, with the bus run's active share (this
    0.3 s drive is 10 % active: not passive, and its outcome says why)."""
    v = report["scorecard"]["runs"]["tdc"]["verdict"]
    assert not v["met"]
    checks = {c["name"]: c for c in v["passive_checks"]}
    assert checks["active share"]["value"] == pytest.approx(1.0 - report["runs"]["hil"]["strut_passive_share"])
    assert v["passive"] == all(c["ok"] for c in checks.values())
    assert "passive road:" in report["scorecard"]["outcome"]["text"]
