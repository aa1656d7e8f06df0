"""plant_sim.hil.rig's tick-flood window on synthetic lockstep traces (no bus): the ECU has caught
up after a flood where its commands stop exceeding the genuine ticks; a late answer to the tick
before (a step without a command, then two) is not an answer to a forged tick."""
from plant_sim.bus import trace as tr
from plant_sim.bus.codec import Codec
from plant_sim.hil import rig

CODEC = Codec()


def _frame(t, msg):
    return tr.Frame(t=t, iface="vcan0", id=msg.arbitration_id, ext=False, rtr=False, data=bytes(msg.data))


def _trace(commands_per_step):
    """One genuine RIG_Tick per step, then that step's number of ECU_ValveCmd frames."""
    frames, c = [], 0
    for k, n in enumerate(commands_per_step):
        frames.append(_frame(k * 1e-3, CODEC.encode_tick(k)))
        for j in range(n):
            frames.append(_frame(k * 1e-3 + (j + 1) * 1e-4, CODEC.encode_valve_cmd(0.0, 0.0, c & 15, k & 15)))
            c += 1
    return tr.Trace(frames=frames, other_lines=[])


def test_answers_to_forged_ticks_end_the_flood_where_they_stop():
    # steps 0-9: a flood's answers (3 a step) up to step 12, then one per tick
    per = [3] * 13 + [1] * 20
    assert rig.ecu_caught_up(_trace(per), 10, horizon=23) == 13


def test_a_late_answer_after_the_flood_is_not_an_answer_to_a_forged_tick():
    per = [3] * 10 + [1] * 8 + [0, 2] + [1] * 13
    assert rig.ecu_caught_up(_trace(per), 10, horizon=23) == 10
    # ... but a second command without a step owed is
    per = [3] * 10 + [1] * 8 + [1, 2] + [1] * 13
    assert rig.ecu_caught_up(_trace(per), 10, horizon=23) == 20
