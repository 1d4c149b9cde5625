"""Property-based fuzzing (hypothesis) of the inputs: CASE and SUBJECT dicts, fit and solve
options, and the command line.  Every input either works or gives a clean error: ValueError (the
API: ``invalid_input`` for solve/simulate), one line and exit 2 (the CLI); no other exception
escapes, no traceback is printed.

The validation layer is fuzzed fully; the solve path with short IPOPT caps.  Examples per test:
the ``ci`` profile (default, bounded so that the module stays under ~60 s); set
``SLIPFIT_FUZZ=long`` for a longer local run (``SLIPFIT_FUZZ=long python -m pytest
tests/test_fuzz.py``).
"""
from __future__ import annotations

import contextlib
import copy
import importlib
import io
import json
import math
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import slipfit
from slipfit.cli import main
from slipfit.fits.fitting.options import resolve_config
from slipfit.fits.subjects.subject import Subject
from slipfit.fits.subjects.targets import TARGET_KINDS
from slipfit.models.case import APEX_KEYS, parse_case
from slipfit.models import status
from slipfit.models.params import COP_LAWS, PARAM_NAMES, PARAM_SPECS, TOUCHDOWN_LAWS

_COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                     HealthCheck.function_scoped_fixture],
               derandomize=True)
settings.register_profile("ci", max_examples=150, **_COMMON)
settings.register_profile("long", max_examples=2000, **{**_COMMON, "derandomize": False})
PROFILE = os.environ.get("SLIPFIT_FUZZ", "ci")
settings.load_profile(PROFILE)
#: Examples of the tests that solve or simulate (they cost 0.1-2 s each).
HEAVY = {"ci": 20, "long": 300}.get(PROFILE, 20)
SIMULATE = {"ci": 60, "long": 1000}.get(PROFILE, 60)
FITS = {"ci": 6, "long": 100}.get(PROFILE, 6)

SPEC_STATUSES = {str(s) for s in status.SPEC_STATUSES}

# ---------------------------------------------------------------------------- strategies
# Inputs are drawn half valid, half a valid input with one mutation (a field replaced by junk, an
# unknown key added, a key removed, a number pushed out of range), so that both the validation and
# the code behind it are reached.
junk = st.recursive(
    st.none() | st.booleans() | st.integers(-10, 10**6) | st.text(max_size=4)
    | st.floats(allow_nan=True, allow_infinity=True),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
    max_leaves=6)
extreme = st.sampled_from([0.0, -1.0, 1e6, -1e-9, math.nan, math.inf, 1e-300])
legs = st.sampled_from([["R", "L"], ["MP", "LP"]])


def maybe(strategy, bad=junk):
    """Mostly ``strategy``, sometimes junk."""
    return st.one_of(strategy, strategy, strategy, bad)

#: Ranges of valid values: walking gaits of the model live here (non-dimensional).
PARAM_RANGES = {"k": (10.0, 40.0), "k_nl": (-5.0, 5.0), "td_angle": (0.2, 0.45), "d": (0.05, 0.25),
                "n_gamma": (2.5, 4.0), "mu": (-0.2, 0.5), "u_td": (-0.1, 0.1), "rho": (0.1, 0.5)}


def _paths(doc, prefix=()):
    """Every (path, value) of a nested dict (lists as leaves)."""
    for k, v in doc.items():
        yield prefix + (k,), v
        if isinstance(v, dict):
            yield from _paths(v, prefix + (k,))


@st.composite
def mutated(draw, valid):
    """A valid document with one mutation."""
    doc = copy.deepcopy(draw(valid))
    paths = [p for p, _ in _paths(doc)]
    kind = draw(st.sampled_from(["replace", "add", "delete", "extreme"]))
    path = draw(st.sampled_from(paths)) if paths else ()
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    if kind == "replace" and path:
        parent[path[-1]] = draw(junk)
    elif kind == "delete" and path:
        del parent[path[-1]]
    elif kind == "extreme" and path:
        nums = [p for p, v in _paths(doc) if isinstance(v, float)]
        if nums:
            p = draw(st.sampled_from(nums))
            node = doc
            for k in p[:-1]:
                node = node[k]
            node[p[-1]] = draw(extreme)
    else:
        target = draw(st.sampled_from([doc] + [v for _, v in _paths(doc) if isinstance(v, dict)]))
        target[draw(st.sampled_from(["options", "Model", "x", "", "height_m"]))] = draw(junk)
    return doc


@st.composite
def valid_cases(draw):
    leg_names = draw(legs)
    cop = draw(st.sampled_from(list(COP_LAWS)))
    touchdown = draw(st.sampled_from(list(TOUCHDOWN_LAWS)))
    symmetric = draw(st.booleans())
    from slipfit.models.params import ModelConfig

    used = ModelConfig(cop=cop, touchdown=touchdown, legs=tuple(leg_names), symmetric=symmetric).used_params
    params = {}
    for name in used:
        lo, hi = PARAM_RANGES[name]
        if name == "k_nl" and draw(st.booleans()):
            continue
        if symmetric or draw(st.booleans()):
            params[name] = draw(st.floats(lo, hi))
        else:
            params[name] = {leg: draw(st.floats(lo, hi)) for leg in leg_names}
    data = COP_LAWS[cop].data
    if data is not None and data.example is not None:  # a law's data field (measured: cop_profile)
        scalars = {n: PARAM_SPECS[n].default for n in PARAM_SPECS}
        scalars.update({n: v for n, v in params.items() if not isinstance(v, dict)})
        params[data.name] = data.example(scalars)
    case = {"model": {"cop": cop, "touchdown": touchdown, "legs": leg_names, "symmetric": symmetric},
            "params": params}
    if draw(st.booleans()):
        case["apex_speed"] = draw(st.floats(0.2, 0.5))
    else:
        case["energy"] = draw(st.floats(1.0, 1.1))
    if draw(st.booleans()):
        case["apex"] = {"leg": leg_names[0], "dx": 0.0, "y": draw(st.floats(0.95, 1.0)),
                        "vx": draw(st.floats(0.2, 0.5))}
    if draw(st.booleans()):
        free = draw(st.lists(st.sampled_from([n for n in used if n != "k_nl"]), max_size=2, unique=True))
        if free:
            case["free"] = free
    if draw(st.booleans()):
        case["subject"] = {"mass_kg": draw(st.floats(40.0, 120.0)),
                           "leg_length_m": draw(st.floats(0.7, 1.1))}
    return case


cases = lambda: st.one_of(valid_cases(), mutated(valid_cases()))  # noqa: E731


@st.composite
def valid_subjects(draw):
    leg_names = draw(legs)
    l0 = draw(st.floats(0.75, 1.1))
    mass = draw(st.floats(40.0, 120.0))

    def per_leg(lo, hi):
        return {leg: draw(st.floats(lo, hi)) for leg in leg_names}

    targets = {}
    for name, (lo, hi) in {"step_length": (0.3, 0.8), "single_support": (0.3, 0.5),
                           "double_support": (0.08, 0.2), "cadence": (80.0, 130.0),
                           "stance_time": (0.55, 0.75)}.items():
        if draw(st.booleans()):
            targets[name] = per_leg(lo, hi)
    s = {"id": draw(st.text("abcdefgh_0123456789", min_size=1, max_size=6)), "mass_kg": mass,
         "leg_length_m": l0, "legs": leg_names, "targets": targets}
    if draw(st.booleans()):
        s["speed_mps"] = draw(st.floats(0.3, 1.5))
    if draw(st.booleans()):
        n = draw(st.integers(3, 12))
        unit = draw(st.sampled_from(["N", "BW"]))
        scale = mass * 9.81 if unit == "N" else 1.0
        peak = draw(st.floats(0.8, 1.4))
        t = [0.6 * i / (n - 1) for i in range(n)]
        fy = [scale * peak * math.sin(math.pi * i / (n - 1)) for i in range(n)]
        s["grf"] = {leg_names[0]: {"t": t, "fy": fy, "unit": unit}}
    if draw(st.booleans()):
        s["model"] = {"cop": draw(st.sampled_from(list(COP_LAWS))), "symmetric": draw(st.booleans())}
    if draw(st.booleans()):
        s["free"] = draw(st.lists(st.sampled_from(["k", "td_angle", "apex_speed"]), min_size=1,
                                  max_size=2, unique=True))
    return s


subjects = lambda: st.one_of(valid_subjects(), mutated(valid_subjects()))  # noqa: E731


fit_options = st.fixed_dictionaries({}, optional={
    "model": maybe(st.sampled_from(list(COP_LAWS) + ["nope"])),
    "free": maybe(st.sampled_from(["k", "k,apex_speed", "mu", "zz", ""])),
    "starts": maybe(st.integers(-2, 3)), "seed": maybe(st.integers(0, 5)),
    "start_method": maybe(st.sampled_from(["sobol", "halton", "random"])),
    "start_box": maybe(st.sampled_from(["walking", "bounds", 1.5, "wide"])),
    "apex_speed": maybe(st.floats(-1.0, 2.0)), "weights": maybe(st.just({"step_length": 1.0})),
    "targets": maybe(st.just(["step_length"])),
    "solve_options": maybe(st.fixed_dictionaries({}, optional={
        "n_intervals": maybe(st.integers(-5, 500)), "degree": maybe(st.integers(-1, 5))})),
    "identifiability": maybe(st.booleans()), "strats": junk})


def _clean(exc: BaseException) -> None:
    """A clean input error: a ValueError with a one-line message."""
    assert isinstance(exc, ValueError), f"{type(exc).__name__} escaped: {exc}"
    assert str(exc) and "\n" not in str(exc), repr(str(exc))


# ---------------------------------------------------------------------------- validation layer
@given(st.one_of(cases(), junk))
def test_parse_case_validates_or_raises_value_error(case):
    try:
        parse_case(copy.deepcopy(case))
    except Exception as exc:  # noqa: BLE001 - the property is about which exceptions escape
        _clean(exc)


@given(st.one_of(subjects(), junk))
def test_subject_validates_or_raises_value_error(raw):
    try:
        s = Subject.from_dict(copy.deepcopy(raw))
    except Exception as exc:  # noqa: BLE001
        _clean(exc)
        return
    assert Subject.from_dict(s.to_dict()).to_dict() == s.to_dict()   # a round trip


@given(subjects(), fit_options)
def test_fit_options_resolve_or_raise_value_error(raw, options):
    try:
        resolve_config(Subject.from_dict(copy.deepcopy(raw)), copy.deepcopy(options))
    except Exception as exc:  # noqa: BLE001
        _clean(exc)


@given(st.dictionaries(st.sampled_from(["n_intervals", "degree", "scheme", "max_refinements",
                                        "periodic_tol", "ipopt", "bogus"]), junk, max_size=3))
def test_solve_options_validate(options):
    from slipfit.ocp.solve import SolveOptions

    try:
        SolveOptions.from_dict(options)
    except Exception as exc:  # noqa: BLE001
        _clean(exc)


# ---------------------------------------------------------------------------- the solve path
@settings(max_examples=SIMULATE)
@given(cases())
def test_simulate_returns_a_result(case):
    res = slipfit.simulate(copy.deepcopy(case), steps=2)
    assert res["status"] in {"simulated", "fell", "invalid_input"}, res
    if res["status"] == "invalid_input":
        assert res["message"] and "\n" not in res["message"]


SHORT = dict(n_intervals=6, max_refinements=0, ipopt={"max_iter": 15, "max_cpu_time": 2.0})


@settings(max_examples=HEAVY)
@given(cases())
def test_solve_returns_a_spec_status(case):
    res = slipfit.solve(copy.deepcopy(case), **SHORT)
    assert res["status"] in SPEC_STATUSES, res["status"]
    assert isinstance(res["message"], str) and res["message"]


#: A cheap fit (fixed COP, the stiffness free, one start, short IPOPT caps): the fuzzing is of the
#: inputs reaching a fit, not of the fit formulation.
FIT_SHORT = dict(model="fixed", free=["k"], start_box=1.0, fallback=False, starts=1,
                 identifiability=False,
                 solve_options={"max_refinements": 0, "ipopt": {"max_iter": 20, "max_cpu_time": 1.0}})


@settings(max_examples=FITS)
@given(valid_subjects())
def test_fit_returns_a_result(raw):
    """Valid subjects (the validation is fuzzed above): a fit result with a SPEC status."""
    try:
        res = slipfit.fit(copy.deepcopy(raw), **FIT_SHORT)
    except ValueError as exc:   # e.g. a model without the subject's needs
        _clean(exc)
        return
    assert res["status"] in SPEC_STATUSES - {"invalid_input"}, res["status"]
    assert isinstance(res.get("quality_warnings"), list)


# ---------------------------------------------------------------------------- the command line
def _stub_heavy(monkeypatch):
    """Replace the numerical work by its validation, so that the CLI is fuzzed in milliseconds:
    solve -> GaitProblem construction, fit -> Subject + options, cohort -> subjects + tasks."""
    solmod = importlib.import_module("slipfit.ocp.solve")
    fitmod = importlib.import_module("slipfit.fits.fitting.fit")
    runmod = importlib.import_module("slipfit.fits.cohort.run")

    def solve(case, **options):
        try:
            solmod.GaitProblem(case, options=options)
        except ValueError as exc:
            return {"status": "invalid_input", "message": str(exc)}
        return {"status": "not_converged", "message": "(stub: not solved)"}

    def fit(subject, **options):
        s = subject if isinstance(subject, Subject) else Subject.from_dict(subject)
        resolve_config(s, options)
        raise _Validated()

    def run_cohort(source, out, models, **kw):
        from slipfit.fits.cohort.variants import resolve_variants

        names = resolve_variants(models)
        subjects, _ = runmod.load_subjects(source, kw.get("subject_ids"))
        runmod.build_tasks(subjects, names, starts=kw.get("starts", 8), seed=kw.get("seed", 0),
                           timeout_s=kw.get("timeout_s"))
        raise _Validated()

    monkeypatch.setattr(solmod, "solve", solve)
    monkeypatch.setattr(fitmod, "fit", fit)
    monkeypatch.setattr(importlib.import_module("slipfit.commands.cohort"), "run_cohort", run_cohort)


class _Validated(BaseException):
    """Raised by the stubs once an input passed validation (the computation is not run); a
    BaseException, so that the CLI boundary lets it through."""


arg_value = st.one_of(st.sampled_from(["0", "-3", "1", "8", "100000", "1.5", "nan", "x", "", "R,L",
                                       "omega2", "k.MP", "--out"]), st.text(max_size=6))


@st.composite
def command_lines(draw, tmp: Path):
    command = draw(st.sampled_from(["solve", "simulate", "fit", "cohort", "ingest", "report"]))
    path = tmp / f"in{draw(st.integers(0, 3))}.json"
    kind = draw(st.sampled_from(["case", "subject", "junk", "bytes", "missing", "folder"]))
    if kind == "case":
        path.write_text(json.dumps(draw(cases()), allow_nan=True))
    elif kind == "subject":
        path.write_text(json.dumps(draw(subjects()), allow_nan=True))
    elif kind == "junk":
        path.write_text(json.dumps(draw(junk), allow_nan=True)[: draw(st.integers(0, 60))])
    elif kind == "bytes":
        path.write_bytes(draw(st.binary(max_size=20)))
    elif kind == "folder":
        path = tmp
    else:
        path = tmp / "missing.json"
    flags = {"solve": ["--intervals", "--out"], "simulate": ["--steps", "--out"],
             "fit": ["--model", "--free", "--starts", "--seed", "--out"],
             "cohort": ["--models", "--workers", "--starts", "--timeout", "--subjects", "--out"],
             "ingest": ["--mass", "--belt-speed", "--leg-length", "--threshold", "--out"],
             "report": ["--map-grid", "--subjects"]}[command]
    argv = [command, str(path)]
    for flag in draw(st.lists(st.sampled_from(flags), max_size=3)):
        value = draw(st.one_of(arg_value, st.sampled_from([str(tmp / "o.json"), "/nonexistent/o.json",
                                                           str(tmp)])))
        argv += [flag, value]
    if command in ("cohort", "ingest") and "--out" not in argv:
        argv += ["--out", str(tmp / "out")]
    if command == "ingest" and "--mass" not in argv:
        argv += ["--mass", "70"]
    if command == "cohort":
        argv += ["--workers", "1", "--no-progress"]
    if command == "report":
        argv += ["--no-map"]
    return argv


def test_cli_gives_a_result_or_one_error_line(monkeypatch):
    _stub_heavy(monkeypatch)
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        # A relative --out value (``--out omega2``) is written into the working directory: keep
        # it inside the temporary folder, never in the checkout.
        monkeypatch.chdir(tmp_path)

        @given(command_lines(tmp_path))
        def check(argv):
            err, out = io.StringIO(), io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
                try:
                    code = main(argv)
                except SystemExit as exc:  # argparse
                    code = exc.code
                except _Validated:
                    return   # valid input: the stub stopped before the computation
            text = err.getvalue()
            assert "Traceback" not in text and code in (0, 1, 2), (argv, code, text)
            if code == 2:
                lines = [line for line in text.splitlines() if line.strip()]
                assert lines and ": error: " in lines[-1], (argv, text)
                assert sum(": error: " in line for line in lines) == 1, (argv, text)

        check()
