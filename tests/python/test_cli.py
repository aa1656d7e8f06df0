"""The `plant-sim` console command: dispatch, help, one-line errors."""
from __future__ import annotations

import importlib
import json

import pytest

from plant_sim import cli


def test_help_lists_every_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in cli.SUBCOMMANDS:
        assert f"  {name} " in out


def test_unknown_command_is_one_line_naming_the_good_ones(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["sm"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "'sm'" in err and "sim" in err and "design" in err


def test_design_runs_through_the_console_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["design", "--params", "seed", "--json"]) == 0
    cfg = json.loads(capsys.readouterr().out)
    assert len(cfg["K"]) == 4


def test_trace_on_a_missing_file_is_a_one_line_error(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    assert cli.main(["trace", str(tmp_path / "none.log")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "none.log" in err


def test_every_subcommand_module_has_a_main() -> None:
    for module, _ in cli.SUBCOMMANDS.values():
        assert callable(importlib.import_module(module).main), module
