"""Figure helpers shared by `make sim`, the HIL rig and the evaluation report (matplotlib, Agg:
no display needed)."""
from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

EVENT_WINDOW_S = (-0.1, 1.4)   # s around a bump's or pothole's start: the hit and the body settling


def pyplot() -> ModuleType:
    """matplotlib.pyplot on the Agg backend (selected before pyplot is first imported)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig: Figure, path: Path, dpi: int = 100) -> Path:
    """Lay out, write and close a figure; returns its path."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path
