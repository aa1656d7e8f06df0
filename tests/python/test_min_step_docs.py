"""The minimum step interval the docs state is the ports' (issue 14: the real-time ports enforce one;
docs/firmware-core.md said 800 us while both ports hold 500 us, half a period)."""
from __future__ import annotations

import re

from plant_sim.paths import ROOT

PORTS = {"firmware/port/linux/vecu.c": "VECU_MIN_STEP_US", "firmware/port/stm32f446/main.c": "PORT_MIN_STEP_US"}
# each doc's sentence on it, the figure in us as group 1
DOCS = {"docs/firmware-core.md": r"keep two steps at least (\d+) us apart",
        "docs/hil.md": r"no two steps closer than half a period \((\d+) us\)"}


def _period_us() -> int:
    h = (ROOT / "firmware/core/ecu.h").read_text()
    return int(re.search(r"#define ECU_STEP_PERIOD_US \((\d+)U\)", h).group(1))


def _min_step_us(path: str, name: str) -> int:
    src = (ROOT / path).read_text()
    m = re.search(rf"#define {name} \(ECU_STEP_PERIOD_US / (\d+)U?L?\)", src)
    assert m, f"{path}: {name} is not ECU_STEP_PERIOD_US / n"
    return _period_us() // int(m.group(1))


def test_both_ports_hold_the_same_minimum_step() -> None:
    assert len({_min_step_us(p, n) for p, n in PORTS.items()}) == 1


def test_the_docs_state_the_ports_minimum_step() -> None:
    want = _min_step_us(*next(iter(PORTS.items())))
    for doc, pattern in DOCS.items():
        m = re.search(pattern, (ROOT / doc).read_text())
        assert m, f"{doc}: no sentence on the minimum step interval ({pattern})"
        assert int(m.group(1)) == want, f"{doc}: {m.group(0)!r}, the ports hold {want} us"
