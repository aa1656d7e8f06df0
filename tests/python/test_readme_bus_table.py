"""README's bus budget table is a view of the DBC: every frame's ID, DLC, period, worst-case bits
and load, and the production total, as plant_sim.bus.trace computes them from dbc/suspension.dbc."""
from __future__ import annotations

import re

from plant_sim.bus.trace import BITRATE, ID_TICK, frame_bits_worst, nominal_bits_per_s
from plant_sim.dbcfile import load_dbc
from plant_sim.paths import ROOT

ROW = re.compile(r"^\| `(\w+)`[^|]*\| 0x([0-9A-F]+) \| (\d+) \| (\d+) ms \| (\d+) \| \+?([\d.]+) % \|$")


def test_readme_bus_table_matches_the_dbc() -> None:
    text = (ROOT / "README.md").read_text()
    rows = {m.group(1): m.groups()[1:] for m in map(ROW.match, text.splitlines()) if m}
    db = load_dbc()
    assert set(rows) == {m.name for m in db.messages}
    for m in db.messages:
        fid, dlc, period, bits, load = rows[m.name]
        want_bits = frame_bits_worst(m.length, m.is_extended_frame)
        assert (int(fid, 16), int(dlc), int(period), int(bits)) == (m.frame_id, m.length, m.cycle_time, want_bits), m.name
        assert float(load) == round(100.0 * want_bits * 1000.0 / m.cycle_time / BITRATE, 2), m.name
    total = re.search(r"\*\*production total\*\*.*\*\*([\d.]+) %\*\*", text)
    assert total and float(total.group(1)) == round(100.0 * nominal_bits_per_s((ID_TICK,)) / BITRATE, 2)
