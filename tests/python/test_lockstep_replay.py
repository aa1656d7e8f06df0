"""The lockstep replay (plant_sim.hil.lockstep_replay) against a fake ECU on python-can's virtual bus: the
trace is cut into periods by the DBC's senders, every answer is compared bit for bit, a missing
answer is a drop, a changed bit a mismatch, and unreplayable recordings are refused."""
import threading

import can
import pytest

from plant_sim.bus.trace import Frame, Trace
from plant_sim.dbcfile import load_dbc
from plant_sim.hil import lockstep_replay as R

DB = load_dbc()
ID = {m.name: m.frame_id for m in DB.messages}


def _f(name, data):
    return Frame(0.0, "vcan0", ID[name], False, False, bytes(data))


def recording(n=40):
    frames = [_f("ECU_Status", [9] * 8)]            # before the first tick: not an answer
    for k in range(n):
        frames += [_f("PLANT_Chassis", [k % 256] * 8), _f("PLANT_Actuator", [1] * 6),
                   _f("RIG_Tick", [k % 256, k // 256])]
        frames.append(_f("ECU_ValveCmd", [k % 256, 2, 3, 4, 5, 6, 7]))
        if k % 10 == 0:
            frames.append(_f("ECU_Status", [k % 256] * 8))
    return Trace(frames, [])


def fake_ecu(bus, answers, stop, corrupt_period=None, silent_period=None):
    """Answers the k-th RIG_Tick with the recording's answers of period k."""
    k = 0
    while not stop.is_set():
        m = bus.recv(0.05)
        if m is None or m.arbitration_id != ID["RIG_Tick"]:
            continue
        if k != silent_period:
            for f in answers[k]:
                data = bytearray(f.data)
                if k == corrupt_period:
                    data[-1] ^= 0x01
                bus.send(can.Message(arbitration_id=f.id, is_extended_id=False, data=data))
        k += 1
    bus.shutdown()


def _run(channel, **kw):
    pers = R.periods(recording())
    stop = threading.Event()
    ecu_bus = can.Bus(interface="virtual", channel=channel)    # on the bus before the first frame
    th = threading.Thread(target=fake_ecu, args=(ecu_bus, [p.answers for p in pers], stop), kwargs=kw)
    th.start()
    try:
        with can.Bus(interface="virtual", channel=channel) as bus:
            return pers, R.replay(pers, bus, timeout_s=0.3)
    finally:
        stop.set()
        th.join()


def test_periods_follow_the_ticks_and_the_dbc_senders():
    pers = R.periods(recording(40))
    assert len(pers) == 40
    assert [f.id for f in pers[0].inputs] == [ID["PLANT_Chassis"], ID["PLANT_Actuator"], ID["RIG_Tick"]]
    assert [f.id for f in pers[0].answers] == [ID["ECU_ValveCmd"], ID["ECU_Status"]]
    assert [f.id for f in pers[1].answers] == [ID["ECU_ValveCmd"]]


def test_a_deterministic_ecu_replays_bit_identical():
    pers, res = _run("replay-ok")
    assert res.met and res.drops == 0 and res.periods == 40
    assert res.compared == {"ECU_ValveCmd": 40, "ECU_Status": 4}
    assert res.identical == res.compared
    assert "met" in R.format_result(res) and "NOT met" not in R.format_result(res)


def test_a_changed_bit_is_a_mismatch_with_its_period():
    _, res = _run("replay-bit", corrupt_period=7)
    assert not res.met
    assert res.identical["ECU_ValveCmd"] == 39
    assert res.first_mismatch["period"] == 7 and res.first_mismatch["message"] == "ECU_ValveCmd"
    assert "NOT met" in R.format_result(res)


def test_a_missing_answer_is_a_drop():
    _, res = _run("replay-drop", silent_period=12)
    assert not res.met and res.drops == 1


@pytest.mark.parametrize("kind", sorted(R.UNREPLAYABLE_FAULTS))
def test_unreplayable_faults_are_refused_with_the_reason(kind):
    with pytest.raises(R.ReplayError, match=kind):
        R.check_replayable({"faults": [{"kind": kind, "start": 1.0, "end": 2.0}]})
    R.check_replayable({"faults": [{"kind": "drop", "start": 1.0, "end": 2.0}]})
