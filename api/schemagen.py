"""Generate the JSON Schemas of the package's inputs from the registries.

The schemas (JSON Schema draft 2020-12) are shipped as package data in ``slipfit/schemas/``
and read by :func:`slipfit.models.schema.validate` at the door of every input; they also
document the contract (SPEC section 9):

==========================  ====================================================================
``case.schema.json``        a CASE of ``slipfit solve``/``simulate`` (``slipfit.solve()``)
``subject.schema.json``     a SUBJECT of ``slipfit fit`` (``slipfit.fit()``), a cohort's subjects
``fit_options.schema.json`` the keyword options of ``slipfit.fit()``
``solve_options.schema.json`` the keyword options of ``slipfit.solve()``
==========================  ====================================================================

Every name the registries define is generated, never written twice: COP and touchdown laws
(their records in :mod:`slipfit.models.laws`), parameter names (:class:`ParamSpec`, with their
unit kinds), the COP laws' data fields (``LawData.schema``, e.g. the ``measured`` law's
``cop_profile``), apex fields, output/target names (the records of :mod:`slipfit.models.outputs`,
with their SI units),
curve units and axes, fit option names, solve option fields and their types.  The nodes the
registries define are made by :func:`slipfit.models.schema.registry_node` (tagged
``x-registry``), which also refreshes them from the live registries when a user registers a law
(:func:`slipfit.models.laws.register_cop_law`).  Ranges and physics are not in the schemas (they stay with :class:`~slipfit.models.params.ParamSpec`, the subject's
own checks and :mod:`slipfit.models.plausibility`).

``python -m slipfit.schemagen`` rewrites the shipped files; ``--check`` exits 1 if they differ
from the generated ones (the test suite checks the same).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import typing
from pathlib import Path
from typing import Any

from slipfit.models.schema import registry_node

DRAFT = "https://json-schema.org/draft/2020-12/schema"
SCHEMA_DIR = Path(__file__).resolve().parent / "schemas"

NUMBER = {"type": "number"}
NUMBER_OR_NULL = {"type": ["number", "null"], "x-expected": "a number"}


def _model_def() -> dict[str, Any]:
    return {
        "type": ["object", "null"], "x-expected": "an object {cop, touchdown, legs, symmetric}",
        "description": "the model's laws and legs (SPEC section 9)",
        "properties": {
            "cop": registry_node("cop_law"),
            "touchdown": registry_node("touchdown_law"),
            "legs": {"type": "array", "minItems": 2, "maxItems": 2,
                     "x-expected": "a list of two leg names",
                     "items": {"type": "string", "minLength": 1},
                     "description": "the two legs' names, e.g. [\"R\", \"L\"] or [\"MP\", \"LP\"]"},
            "symmetric": {"type": "boolean",
                          "description": "identical legs, periodic after one step"},
            "vbla_normalised": {"type": "boolean",
                                "description": "VBLA with the unit velocity vector (SPEC section 5)"},
        },
        "additionalProperties": False,
    }


def _params_def() -> dict[str, Any]:
    return registry_node("params")


def _free_def(quantities: tuple[str, ...]) -> dict[str, Any]:
    return registry_node("free", {"x-quantities": list(quantities)})


def _apex_def() -> dict[str, Any]:
    from slipfit.models.case import APEX_KEYS

    words = {"leg": "stance leg", "dx": "x - p, COM ahead of the stance COP (l0)",
             "y": "COM height (l0)", "vx": "forward COM speed (sqrt(g l0))",
             "cop_progress": "p - p(TD) of the stance leg (l0)",
             "cop_speed": "dp/dt of the stance leg (sqrt(g l0))",
             "theta_td": "that leg's touchdown angle (rad)"}
    props = {k: ({"type": "string", "description": words.get(k, k)} if k == "leg"
                 else {**NUMBER_OR_NULL, "description": words.get(k, k)}) for k in APEX_KEYS}
    return {"type": ["object", "null"], "x-expected": "an object {dx, y, vx, ...}",
            "description": "apex state relative to the stance COP (the start of a simulation, "
                           "an initial guess of a solve)",
            "properties": props, "additionalProperties": False}


def case_schema() -> dict[str, Any]:
    """The CASE schema (SPEC section 9)."""
    from slipfit.models.case import GAIT_QUANTITIES

    return {
        "$schema": DRAFT,
        "title": "slipfit CASE",
        "description": "Input of `slipfit solve` / `slipfit simulate` and slipfit.solve() / "
                       "slipfit.simulate() (SPEC section 9). Types, shapes and names only; "
                       "ranges are checked by the package.",
        "type": "object", "x-expected": "a JSON object",
        "properties": {
            "model": _model_def(),
            "params": _params_def(),
            "apex_speed": {**NUMBER_OR_NULL, "description": "apex speed, non-dimensional (sqrt(g l0))"},
            "energy": {**NUMBER_OR_NULL, "description": "mechanical energy E~, non-dimensional (m g l0)"},
            "free": _free_def(GAIT_QUANTITIES),
            "apex": _apex_def(),
            "subject": {"type": ["object", "null"], "x-expected": "an object {mass_kg, leg_length_m}",
                        "description": "SI scale of the outputs",
                        "properties": {"mass_kg": {**NUMBER, "description": "body mass, kg"},
                                       "leg_length_m": {**NUMBER, "description": "leg length l0, m"}},
                        "required": ["mass_kg", "leg_length_m"], "additionalProperties": False},
        },
        "additionalProperties": False,
    }


# ------------------------------------------------------------------------------- SUBJECT
def _curve_def(kind: str) -> dict[str, Any]:
    from slipfit.fits.subjects.targets import CURVE_AXES, CURVE_FIELDS, GRF_UNITS, POWER_UNITS

    units = GRF_UNITS if kind == "grf" else POWER_UNITS
    numbers = {"type": "array", "items": {"type": "number"}, "x-expected": "a list of numbers"}
    props: dict[str, Any] = {"t": {**numbers, "description": "time from that leg's touchdown, s "
                                                              "(or % of the gait cycle)"},
                             "unit": {"enum": list(units)},
                             "axis": {"enum": list(CURVE_AXES)}}
    for f in CURVE_FIELDS[kind]:
        props[f] = {"type": ["array", "null"], "items": {"type": "number"},
                    "x-expected": "a list of numbers"}
    for f in CURVE_FIELDS[kind]:
        props[f"{f}_sd"] = {"type": ["array", "null"], "items": {"type": "number"},
                            "x-expected": "a list of numbers",
                            "description": f"standard deviation of {f} per sample"}
    props["n_stances"] = {"type": ["integer", "null"], "x-expected": "an integer",
                          "description": "number of stances averaged"}
    return {"type": ["object", "null"], "x-expected": "an object {leg: curve}",
            "description": f"{kind} curves per leg over one stance",
            "additionalProperties": {"type": "object", "x-expected": "an object {t, unit, ...}",
                                     "properties": props, "required": ["t", "unit"],
                                     "additionalProperties": False}}


def _targets_def(what: str = "") -> dict[str, Any]:
    """The targets (or, with ``what``, e.g. "standard deviation of", their spread): the output
    records that may be targets (:data:`slipfit.models.outputs.OUTPUTS`), in their SI units."""
    from slipfit.models.outputs import OUTPUTS

    props = {}
    for spec in OUTPUTS.values():
        if not spec.target:
            continue
        words = f"{what} the target, " if what else ""
        desc = f"{spec.description}; {words}{'per leg' if spec.per_leg else 'per gait'}, {spec.si_unit}"
        if spec.per_leg:
            props[spec.name] = {"type": "object", "minProperties": 1,
                                "x-expected": "an object {leg: number}",
                                "additionalProperties": {"type": "number"}, "description": desc}
        else:
            props[spec.name] = {"type": "number", "description": desc}
    return {"type": ["object", "null"], "x-expected": "an object {output: value}",
            "description": (f"{what} each target (a subset of targets), SI" if what else
                            "measured gait outputs in SI (SPEC sections 6, 9)"),
            "properties": props, "additionalProperties": False}


def subject_schema() -> dict[str, Any]:
    """The SUBJECT schema (SPEC section 9 fit contract)."""
    return {
        "$schema": DRAFT,
        "title": "slipfit SUBJECT",
        "description": "Input of `slipfit fit` and slipfit.fit(), one row of a cohort (SPEC "
                       "section 9). SI units. Types, shapes and names only; ranges and "
                       "plausibility are checked by the package.",
        "type": "object", "x-expected": "a JSON object",
        "properties": {
            "id": {"type": ["string", "integer"], "x-expected": "a string"},
            "mass_kg": {**NUMBER, "description": "body mass, kg"},
            "leg_length_m": {**NUMBER, "description": "leg length l0, m"},
            "legs": {"type": ["array", "null"], "minItems": 2, "maxItems": 2,
                     "x-expected": "a list of two leg names", "items": {"type": "string"}},
            "speed_mps": {**NUMBER_OR_NULL, "description": "walking speed (stride length / "
                                                           "stride time), m/s"},
            "targets": _targets_def(),
            "spread": _targets_def("standard deviation of"),
            "grf": _curve_def("grf"),
            "power": _curve_def("power"),
            "model": _model_def(),
            "params": _params_def(),
            "free": _free_def(("apex_speed",)),
            "provenance": {"type": ["object", "null"], "x-expected": "an object",
                           "description": "where the data come from (free form)"},
        },
        "required": ["mass_kg", "leg_length_m"],
        "additionalProperties": False,
    }


# ------------------------------------------------------------------------------- options
def _python_type(tp: Any) -> dict[str, Any]:
    """JSON type of a dataclass field's annotation (int, float, str, bool, X | None)."""
    if isinstance(tp, str):  # postponed annotations
        tp = eval(tp, {"tuple": tuple})  # noqa: S307 - the package's own annotations
    args = typing.get_args(tp)
    if args and type(None) in args:
        inner = [a for a in args if a is not type(None)]
        t = _python_type(inner[0])
        return {"type": [t["type"], "null"], "x-expected": t["x-expected"]}
    names = {int: ("integer", "an integer"), float: ("number", "a number"),
             str: ("string", "a string"), bool: ("boolean", "true or false")}
    if tp in names:
        return {"type": names[tp][0], "x-expected": names[tp][1]}
    return {}


def solve_options_schema() -> dict[str, Any]:
    """The schema of ``slipfit.solve(case, **options)`` (the fields of SolveOptions)."""
    from slipfit.ocp.solve import SolveOptions

    hints = typing.get_type_hints(SolveOptions)
    props: dict[str, Any] = {}
    for f in dataclasses.fields(SolveOptions):
        if f.name == "ipopt":
            props[f.name] = {"type": "object", "x-expected": "an object {IPOPT option: value}",
                             "description": "extra IPOPT options"}
        else:
            props[f.name] = _python_type(hints.get(f.name, f.type))
    return {"$schema": DRAFT,
            "title": "slipfit solve options",
            "description": "Keyword options of slipfit.solve() (slipfit.ocp.solve.SolveOptions).",
            "type": "object", "x-expected": "an object", "properties": props,
            "additionalProperties": False}


#: JSON types of the fit options (names from :data:`slipfit.fits.fitting.options`); an option
#: missing here is still listed (as known), with no type constraint.
FIT_OPTION_TYPES: dict[str, Any] = {
    "model": lambda: {"anyOf": [{"type": "string"}, {k: v for k, v in _model_def().items()
                                                     if k not in ("x-expected",)} | {"type": "object"}],
                      "x-expected": "a COP law name or a model object"},
    "free": lambda: {"anyOf": [{"type": "string"}, _free_def(("apex_speed",)) | {"type": "array"}],
                     "x-expected": "a list of names or \"a,b\""},
    "params": lambda: _params_def(),
    "apex_speed": lambda: {**NUMBER_OR_NULL, "description": "start (or fixed) apex speed, non-dimensional"},
    "apex_speed_mps": lambda: {**NUMBER_OR_NULL, "description": "start (or fixed) apex speed, m/s"},
    "weights": lambda: {"type": ["object", "null"], "x-expected": "an object {name: number}",
                        "additionalProperties": {"type": "number"}},
    "targets": lambda: {"type": ["array", "null"], "items": {"type": "string"},
                        "x-expected": "a list of target names"},
    "starts": lambda: {"type": "integer", "x-expected": "an integer"},
    "seed": lambda: {"type": "integer", "x-expected": "an integer"},
    "start_method": lambda: {"enum": ["sobol", "halton"]},
    "start_box": lambda: {"anyOf": [{"enum": ["walking", "bounds"]}, {"type": "number"}],
                          "x-expected": "\"walking\", \"bounds\" or a number"},
    "apex_speed_bounds": lambda: {"type": "array", "minItems": 2, "maxItems": 2,
                                  "items": {"type": "number"}, "x-expected": "a pair of numbers"},
    "solve_options": lambda: {k: v for k, v in solve_options_schema().items()
                              if k not in ("$schema", "title")} | {"type": ["object", "null"]},
    "warm": lambda: {"description": "a previous FitResult (Python API only)"},
    "identifiability": lambda: {"type": "boolean", "x-expected": "true or false"},
    "fallback": lambda: {"type": "boolean", "x-expected": "true or false"},
    "walking_speed": lambda: {"enum": list(_fit_modes()[0]),
                              "description": "how the subject's walking speed enters the fit"},
    "plausibility": lambda: {"type": ["null", "boolean", "object"],
                             "x-expected": "null, true, false or an object of plausibility bounds",
                             "description": "plausibility checks (fields checked by "
                                            "slipfit.fits.fitting.plausibility.PlausibilityOptions)"},
    "stability": lambda: {"enum": list(_fit_modes()[1]),
                          "description": "the best gait's return-map stability: reported, used "
                                         "to select among optima, or off"},
    "uncertainty": lambda: {"type": ["null", "boolean", "object"],
                            "x-expected": "null, true, false or an object {method, level, noise_pct}",
                            "description": "confidence intervals (fields checked by "
                                           "slipfit.fits.fitting.uncertainty.UncertaintyOptions)"},
    "progress": lambda: {"description": "a callable called with each finished start (Python API "
                                        "only)"},
}


def _fit_modes() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The fit layer's walking-speed and stability modes (read, not written again)."""
    from slipfit.fits.fitting.objective import WALKING_SPEED_MODES
    from slipfit.fits.fitting.options import STABILITY_MODES

    return WALKING_SPEED_MODES, STABILITY_MODES


def fit_options_schema() -> dict[str, Any]:
    """The schema of ``slipfit.fit(subject, **options)`` (names from the fit layer)."""
    from slipfit.fits.fitting.options import OPTION_NAMES

    props = {name: FIT_OPTION_TYPES[name]() if name in FIT_OPTION_TYPES else {}
             for name in OPTION_NAMES}
    return {"$schema": DRAFT,
            "title": "slipfit fit options",
            "description": "Keyword options of slipfit.fit(); they override the subject's "
                           "model/params/free (SPEC section 9).",
            "type": "object", "x-expected": "an object", "properties": props,
            "additionalProperties": False}


GENERATORS = {"case": case_schema, "subject": subject_schema, "fit_options": fit_options_schema,
              "solve_options": solve_options_schema}


def generate(name: str) -> dict[str, Any]:
    """The generated schema ``name`` (one of :data:`slipfit.models.schema.SCHEMA_NAMES`)."""
    return GENERATORS[name]()


def text(schema: dict[str, Any]) -> str:
    """The file text of a schema (stable: indented, keys in insertion order)."""
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python -m slipfit.schemagen [--check]``: write (or compare) the shipped schemas."""
    ap = argparse.ArgumentParser(prog="python -m slipfit.schemagen", description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a shipped schema differs")
    args = ap.parse_args(argv)
    bad = []
    for name in GENERATORS:
        path = SCHEMA_DIR / f"{name}.schema.json"
        new = text(generate(name))
        if args.check:
            if not path.is_file() or path.read_text(encoding="utf-8") != new:
                bad.append(path.name)
        else:
            SCHEMA_DIR.mkdir(exist_ok=True)
            path.write_text(new, encoding="utf-8")
            print(f"wrote {path}")
    if bad:
        print(f"out of date: {', '.join(bad)} (run python -m slipfit.schemagen)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
