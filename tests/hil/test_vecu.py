"""Virtual ECU robustness on a live vcan bus: malformed and foreign frames, a random-frame flood,
socket receive-queue overflow (SO_RXQ_OVFL -> ST_RxOverflow), clean SIGTERM exit with summary."""
import json
import signal
import subprocess
import time

import can
import pytest

from conftest import IFACE, needs_vcan, vecu_path

pytestmark = needs_vcan


@pytest.fixture
def ecu(tmp_path):
    stats = tmp_path / "ecu.json"
    logf = open(tmp_path / "ecu.log", "wb")
    p = subprocess.Popen([vecu_path(), "-i", IFACE, "--lockstep", "--stats", str(stats)], stderr=logf)
    t_end = time.time() + 20
    while b"vecu: running" not in (tmp_path / "ecu.log").read_bytes() and time.time() < t_end:
        time.sleep(0.05)
    bus = can.Bus(interface="socketcan", channel=IFACE,
                  can_filters=[{"can_id": 0x080, "can_mask": 0x7FF}, {"can_id": 0x300, "can_mask": 0x7FF}])
    yield p, bus, stats, tmp_path
    bus.shutdown()
    if p.poll() is None:
        p.kill()
    logf.close()


def _tick(bus, k):
    bus.send(can.Message(arbitration_id=0x7F0, data=bytes([k & 0xFF, k >> 8]), is_extended_id=False))


def _answers(bus, n_ticks, start=0, timeout=2.0):
    got = []
    for k in range(start, start + n_ticks):
        _tick(bus, k)
        t_end = time.time() + timeout
        while time.time() < t_end:
            m = bus.recv(timeout)
            if m is not None and m.arbitration_id == 0x080:
                got.append(m)
                break
    return got


def _status_frames(bus, n_ticks, start=0):
    """The ECU_Status frames of n_ticks lockstep steps (each tick waits for its ECU_ValveCmd)."""
    status = []
    for k in range(start, start + n_ticks):
        _tick(bus, k)
        t_end = time.time() + 2
        while time.time() < t_end:
            m = bus.recv(0.5)
            if m is None:
                continue
            if m.arbitration_id == 0x300:
                status.append(m)
            if m.arbitration_id == 0x080:
                break
    return status


def _stop(p, stats):
    p.send_signal(signal.SIGTERM)
    assert p.wait(10) == 0
    return json.loads(stats.read_text())


def test_survives_malformed_foreign_and_random_frames(ecu):
    p, bus, stats, tmp = ecu
    for spec in ("101#00", "102#", "101#R", "12345678#0011", "101#FFFFFFFFFFFFFFFF", "7F0#01",
                 "7F0#", "102#00112233445566", "050#1122334455667788", "101##0112233"):
        subprocess.run(["cansend", IFACE, spec], check=False, capture_output=True)
    # random IDs 0x100-0x103 and 0x7F0, random DLC and payload
    for ident in ("101", "102", "7F0"):
        subprocess.run(["cangen", IFACE, "-I", ident, "-L", "r", "-D", "r", "-g", "0.2", "-n", "300"],
                       check=False, capture_output=True)
    subprocess.run(["cangen", IFACE, "-I", "r", "-L", "r", "-D", "r", "-g", "0.2", "-n", "300", "-e"],
                   check=False, capture_output=True)
    assert p.poll() is None, "the ECU died on malformed input"
    got = _answers(bus, 5, start=40000)
    assert len(got) == 5            # still answering every tick
    st = _stop(p, stats)
    assert st["steps"] >= 5 and st["rx_ignored"] == 0   # foreign IDs never reach the core
    assert st["rx_bad_dlc"] + st["rx_bad_crc"] + st["rx_bad_counter"] > 0
    assert st["raw_extended"] == 0 and st["raw_rtr"] == 0   # dropped by the kernel filter already


def test_receive_queue_overflow_is_counted_and_reported(ecu):
    p, bus, stats, tmp = ecu
    p.send_signal(signal.SIGSTOP)
    subprocess.run(["cangen", IFACE, "-I", "101", "-L", "8", "-D", "r", "-g", "0", "-n", "4000", "-i"],
                   check=False, capture_output=True)
    p.send_signal(signal.SIGCONT)
    time.sleep(0.5)
    status = _status_frames(bus, 12, start=100)
    st = _stop(p, stats)
    assert st["rxq_ovfl_drops"] > 0
    assert any(m.data[7] & 0x04 for m in status), "ST_RxOverflow (bit 58) not reported"


def test_sigterm_clean_exit_with_summary(ecu):
    p, bus, stats, tmp = ecu
    _answers(bus, 3)
    st = _stop(p, stats)
    assert st["steps"] == 3 and st["tx_frames"] == 4    # 3 commands + the first status
    assert "summary" in (tmp / "ecu.log").read_text()


def test_error_frames_from_user_space_are_not_controller_health(ecu):
    # issue 14: an error frame any process can write (bus-off, controller error passive) was
    # counted as the controller's; only the kernel's own reports count (MSG_DONTROUTE unset)
    p, bus, stats, tmp = ecu
    for spec in ("20000040#0000000000000000", "20000004#0030000000000000"):
        for _ in range(3):
            subprocess.run(["cansend", IFACE, spec], check=False, capture_output=True)
    status = _status_frames(bus, 12)
    st = _stop(p, stats)
    assert st["rx_error_frames"] == 0 and st["rx_error_frames_forged"] == 6
    assert status and all((m.data[7] >> 3) == 0 for m in status)   # CanErrorPassive, BusOffCount
