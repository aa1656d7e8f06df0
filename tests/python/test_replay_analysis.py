"""plant_sim.hil.replay's analysis on synthetic traces (no bus): commands matched to the sample
their CMD_SensorCounter names, compared with the recording up to the first timing departure, and
the supervisor's timing around an interruption."""
import numpy as np

from plant_sim.bus import trace as tr
from plant_sim.bus.codec import Codec
from plant_sim.bus.flags import FLAG
from plant_sim.hil import replay as rp
from plant_sim.physics.sensors import StrutMeasurement

CODEC = Codec()


def _frame(t, msg):
    return tr.Frame(t=t, iface="vcan0", id=msg.arbitration_id, ext=False, rtr=False, data=bytes(msg.data))


def _sensors(t, k):
    return [_frame(t, m) for m in CODEC.encode_sensors(StrutMeasurement(0.0, 0.0, 0.0, 0.0, 1.05e7, 1.05e7), k & 15)]


def _cmd(t, k, v, strut=1):
    return _frame(t, CODEC.encode_valve_cmd(v, 10.0 * v, k & 15, k & 15, strut_active=bool(strut)))


def _status(t, k, state, flags=0):
    return _frame(t, CODEC.encode_status(k & 15, state=state, fault_flags=flags))


def _recording(n):
    frames = []
    for k in range(n):
        t = k * 1e-3
        frames += _sensors(t, k)
        frames.append(_frame(t, CODEC.encode_tick(k)))
        frames.append(_cmd(t + 2e-4, k, 0.0 if k < 3 else 0.1 * k, strut=int(k >= 3)))
    return tr.Trace(frames=frames, other_lines=[])


def test_commands_equal_until_the_timing_departs():
    n = 10
    rec = rp.recorded_commands(_recording(n), CODEC)
    frames = []
    for k in range(n):
        t = k * 1e-3
        frames += _sensors(t, k)
        frames.append(_cmd(t + 3e-4, k, 0.0 if k < 3 else 0.1 * k, strut=int(k >= 3)))
        if k == 1:       # an INIT timer step: harmless
            frames.append(_cmd(t + 9e-4, k, 0.0, strut=0))
        if k == 6:       # a timer step while the law runs: the departure
            frames.append(_cmd(t + 9e-4, k, 0.6, strut=1))
    rep, ts = rp.replayed_commands(tr.Trace(frames=frames, other_lines=[]), CODEC)
    assert len(rep) == n and ts[3] == 3e-3
    c = rp.compare_commands(rec, rep)
    assert c["timing_departure"] == 6 and c["differ_before_departure"] == 0
    assert c["extra_steps"] == 2 and c["no_command"] == 0


def test_a_different_command_before_the_departure_is_counted():
    n = 6
    rec = rp.recorded_commands(_recording(n), CODEC)
    frames = []
    for k in range(n):
        frames += _sensors(k * 1e-3, k)
        frames.append(_cmd(k * 1e-3 + 3e-4, k, 0.0 if k < 3 else 0.1 * k + (0.05 if k == 4 else 0.0),
                           strut=int(k >= 3)))
    c = rp.compare_commands(rec, rp.replayed_commands(tr.Trace(frames=frames, other_lines=[]), CODEC)[0])
    assert c["timing_departure"] == n and c["differ_before_departure"] == 1
    assert c["first_difference_before_departure"] == 4


def test_supervisor_timing_of_a_stop():
    frames, t_fault = [], 5e-3
    for k in range(5):
        frames += _sensors(k * 1e-3, k)
        frames.append(_cmd(k * 1e-3 + 3e-4, k, 1.0))
    frames.append(_cmd(t_fault + 1e-3, 4, 0.5, strut=0))                                  # passive
    frames.append(_status(t_fault + 9e-3, 0, state=2, flags=FLAG["CHS_TIMEOUT"]))          # DEGRADED
    frames.append(_cmd(t_fault + 30e-3, 4, 0.0, strut=0))                                 # 0 V
    frames.append(_status(t_fault + 31e-3, 1, state=3))                                   # FAILSAFE
    s = rp.supervisor_timing(tr.Trace(frames=frames, other_lines=[]), CODEC, t_fault, None)
    assert (s["passive_ms"], s["detect_ms"], s["zero_v_ms"], s["failsafe_ms"]) == (1.0, 9.0, 30.0, 31.0)
    # after the answer to the last sample (4.3 ms): the passive command is the ECU's next step, 0 V
    # the one after it, however long the host took between them
    assert (s["passive_steps"], s["zero_v_steps"]) == (1, 2)
    assert s["strut_active_before"]
    assert s["recover_ms"] is None
