"""The ``slipfit`` subcommands, one module each (its argparse parser and its run function).

Every module has ``add_parser(subparsers)``, which registers the subcommand and sets ``func`` to
its ``run(args) -> exit code``.  :data:`SUBCOMMANDS` lists them in the order of ``slipfit
--help`` with their one-line help, so that the command line imports only the module of the
command it runs (a module imports its heavy dependencies inside ``run``); :data:`COMMANDS`, the
tuple of all the modules, and the modules as attributes (``slipfit.commands.solve``) are
imported on first access.
"""
from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any, NamedTuple


class Subcommand(NamedTuple):
    """A subcommand: its name on the command line, its module, its line in ``slipfit --help``."""

    name: str
    module: str
    help: str


SUBCOMMANDS = (
    Subcommand("simulate", "simulate", "simulate a CASE from its apex state (no solving)"),
    Subcommand("solve", "solve", "find the periodic gait of a CASE (multi-phase NLP, IPOPT), verified"),
    Subcommand("map", "solution_map", "solution map over two quantities (thesis Fig. 3.9): periodic "
                                      "or not, stable or not, walking speed"),
    Subcommand("ingest", "ingest", "lab files of one trial -> subject JSON (SPEC sec. 9)"),
    Subcommand("ingest-dir", "ingest_dir", "a lab folder of trials -> subjects, a tidy table for "
                                           "slipfit cohort, and per-condition mean +- SD subjects"),
    Subcommand("fit", "fit", "fit the model to a subject's gait data"),
    Subcommand("predict", "predict", "the fitted subject's gait at another walking speed"),
    Subcommand("cohort", "cohort", "fit a cohort of subjects x model variants into a folder"),
    Subcommand("report", "report", "figures and a Markdown report of a store of fits"),
)

HELP = {c.name: c.help for c in SUBCOMMANDS}

_MODULES = tuple(c.module for c in SUBCOMMANDS)


def command_module(name: str) -> ModuleType:
    """The module of subcommand ``name`` (e.g. ``"ingest-dir"``), imported now."""
    for c in SUBCOMMANDS:
        if c.name == name:
            return importlib.import_module(f"{__name__}.{c.module}")
    raise KeyError(name)


def __getattr__(name: str) -> Any:
    if name == "COMMANDS":
        return tuple(importlib.import_module(f"{__name__}.{m}") for m in _MODULES)
    if name in _MODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["COMMANDS", "HELP", "SUBCOMMANDS", "Subcommand", "command_module", *_MODULES]
