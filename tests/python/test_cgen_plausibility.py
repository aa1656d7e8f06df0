"""plant_sim.bus.cgen: the core's plausibility checks come from the DBC's signal minimum/maximum."""
import cantools

from plant_sim.bus import cgen
from plant_sim.dbcfile import load_dbc
from plant_sim.paths import DBC_PATH


def test_checked_signals_are_those_with_a_range_narrower_than_the_field():
    db = load_dbc(DBC_PATH)
    checked = {m.name: [s.name for s in cgen.plausibility_signals(m)] for m in cgen.checked_messages(db)}
    # the RX table's rows; RIG_Tick (no E2E) and the ECU's own frames are not checked here
    assert set(checked) == {"PLANT_Chassis", "PLANT_Actuator"}
    for name, sigs in checked.items():
        for s in db.get_message_by_name(name).signals:
            lo, hi = cgen._field_range(s)
            narrower = s.minimum > lo + abs(s.scale) * 1e-6 or s.maximum < hi - abs(s.scale) * 1e-6
            assert (s.name in sigs) == narrower, s.name


def test_a_new_signal_with_a_range_is_checked_without_a_hand_edit(tmp_path):
    text = DBC_PATH.read_text().replace(
        ' SG_ ACT_CRC : 0|8@1+ (1,0) [0|255] "" ECU\n',
        ' SG_ ACT_CRC : 0|8@1+ (1,0) [0|255] "" ECU\n SG_ ACT_Probe : 13|3@1- (1,0) [-2|2] "" ECU\n')
    dbc = tmp_path / "suspension.dbc"
    dbc.write_text(text)
    _, src = cgen.render_plausibility(cantools.database.load_file(str(dbc)), "suspension", "dbc/x.dbc")
    assert "suspension_plant_actuator_act_probe_is_in_range(msg_p->act_probe) && ok;" in src
