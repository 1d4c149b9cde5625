"""The command modules (api/commands): one parser per subcommand with its run function, the
shared input reader and summary, and ``python -m slipfit``."""
from __future__ import annotations

import argparse
import json
import subprocess
import sys

import pytest

from slipfit import __version__
from slipfit.cli import build_parser
from slipfit.commands import COMMANDS
from slipfit.commands.common import InvalidInput, load_json, summarise
from slipfit.models.outputs import output_unit


def test_every_command_module_registers_its_subcommand_and_run_function():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    names = []
    for module in COMMANDS:
        p = module.add_parser(sub)
        names.append(p.prog.split()[-1])
        assert p.get_default("func") is module.run
    assert names == ["simulate", "solve", "map", "ingest", "ingest-dir", "fit", "predict", "cohort", "report"]
    args = build_parser().parse_args(["cohort", "stroke", "--out", "D", "--models", "omega2,tan"])
    assert args.func.__module__ == "slipfit.commands.cohort" and args.models == "omega2,tan"


def test_load_json_names_the_file(tmp_path):
    good = tmp_path / "c.json"
    good.write_text('{"a": [1, 2.5]}')
    assert load_json(str(good)) == {"a": [1, 2.5]}
    with pytest.raises(InvalidInput, match="missing.json: file not found"):
        load_json(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InvalidInput, match="bad.json: not valid JSON"):
        load_json(str(bad))


def test_summary_lists_each_output_with_its_unit():
    text = summarise({"status": "solved", "message": "ok", "periodicity_residual": 1.5e-9,
                      "outputs": {"speed": 0.35}, "outputs_si": {"step_length": {"R": 0.61, "L": 0.6}}})
    lines = text.splitlines()
    assert lines[:3] == ["status: solved", "message: ok", "periodicity residual: 1.5e-09"]
    assert f"  {'speed':20s} 0.35  [{output_unit('speed', False)}]" in lines
    assert f"  {'step_length':20s} R: 0.61  L: 0.6  [{output_unit('step_length', True)}]" in lines
    assert lines.index("outputs (non-dimensional):") < lines.index("outputs_si (SI):")


def test_python_dash_m_slipfit(tmp_path):
    out = subprocess.run([sys.executable, "-m", "slipfit", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"slipfit {__version__}"
    none = subprocess.run([sys.executable, "-m", "slipfit"], capture_output=True, text=True)
    assert none.returncode == 2 and "COMMAND" in none.stdout
    bad = tmp_path / "case.json"
    bad.write_text(json.dumps({"model": {"cop": "nope"}}))
    res = subprocess.run([sys.executable, "-m", "slipfit", "simulate", str(bad)], capture_output=True,
                         text=True)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert res.stderr.startswith("slipfit simulate: error:") and "Traceback" not in res.stderr
