"""Start-up of the command line: ``slipfit solve``, ``slipfit --help`` and ``slipfit solve --help``
import neither the plotting, data-frame and distributed libraries, nor scipy.optimize (0.3-0.7 s
of import), nor the fitting layer (a behaviour test of what is imported, in a fresh interpreter;
no timings)."""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import textwrap

import pytest

HEAVY = ("matplotlib", "dask", "distributed", "pandas", "slipfit.fits", "scipy.optimize")

_PROBE = textwrap.dedent("""
    import json, sys
    {body}
    heavy = {heavy!r}
    print(json.dumps(sorted(m for m in sys.modules
                            if any(m == h or m.startswith(h + ".") for h in heavy))))
""")


def _imported(body: str) -> list[str]:
    code = _PROBE.format(body=textwrap.dedent(body), heavy=HEAVY)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_importing_the_solve_command_imports_nothing_heavy():
    assert _imported("import slipfit.commands.solve") == []


@pytest.mark.parametrize("argv", [["--help"], ["solve", "--help"], []])
def test_help_imports_nothing_heavy(argv):
    body = f"""
from slipfit.cli import main
try:
    main({argv!r})
except SystemExit:
    pass
"""
    assert _imported(body) == []


def test_slipfit_solve_imports_nothing_heavy(tmp_path):
    body = f"""
from slipfit.cli import main
code = main(["solve", "builtin:geyer_2006", "--out", {str(tmp_path / "r.json")!r}])
assert code == 0, code
"""
    assert _imported(body) == []
    assert json.loads((tmp_path / "r.json").read_text())["status"] == "solved"


def test_the_commands_still_load_on_demand():
    import slipfit.commands as commands

    # every table row's module registers exactly the command of that row (the table of names
    # and help lines the CLI lists without importing the modules cannot drift from them)
    for c in commands.SUBCOMMANDS:
        sub = argparse.ArgumentParser(prog="slipfit").add_subparsers()
        commands.command_module(c.name).add_parser(sub)
        assert list(sub.choices) == [c.name], (c, list(sub.choices))
    assert [m.__name__.rsplit(".", 1)[1] for m in commands.COMMANDS] == \
        [c.module for c in commands.SUBCOMMANDS]
    assert commands.command_module("ingest-dir") is commands.ingest_dir
    with pytest.raises(AttributeError):
        commands.no_such_command
