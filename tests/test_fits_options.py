"""A fit's options and IPOPT settings (fits/fitting/options.py): the layers merge as documented,
and every start records the IPOPT options its solves actually ran with, checked against what
the NLP's IPOPT solver was built with (a spy on GaitNLP.solver)."""
from __future__ import annotations

import copy
import importlib

import pytest

from slipfit.fits.cohort.batch import fit_options_with_timeout
from slipfit.fits.fitting.fit import fit
from slipfit.fits.fitting.options import (CONTINUATION_JUMP_IPOPT, FIT_SOLVE_DEFAULTS,
                                          SEEDED_START_IPOPT, ipopt_layers, resolve_config)
from slipfit.fits.subjects.subject import Subject
from slipfit.ocp.transcription import GaitNLP

from _fit_synth import synthetic_subject  # registered by conftest.py

TAN = {"model": {"cop": "tan", "symmetric": True, "legs": ["R", "L"]},
       "params": {"k": 20.0, "td_angle": 0.35, "d": 0.15, "n_gamma": 3.0}, "apex_speed": 0.35}
FREE = ["k", "td_angle", "d", "apex_speed"]
MODEL = TAN["model"]
#: A user IPOPT override (CPU cap 14 s instead of the fit's 15 s, a looser acceptable tolerance):
#: visible in every solve, without changing what the fit finds.
USER = {"max_cpu_time": 14.0, "acceptable_tol": 1e-5}


@pytest.fixture(scope="module")
def tan_subject():
    return synthetic_subject(TAN)[0]


def test_user_ipopt_options_merge_over_the_fit_defaults_and_under_the_step_caps(tan_subject):
    cfg = resolve_config(Subject.from_dict(tan_subject),
                         {"solve_options": {"ipopt": {"max_iter": 500, **USER}}, "free": FREE,
                          "model": MODEL})
    layers = cfg.to_dict()["ipopt_layers"]
    assert layers == ipopt_layers(cfg.solve_options)
    fit_layer = layers["fit"]
    assert fit_layer["max_iter"] == 500 and fit_layer["max_cpu_time"] == 14.0
    assert fit_layer["tol"] == FIT_SOLVE_DEFAULTS["ipopt"]["tol"]            # default kept
    # a step's own caps win over the problem's options (the ocp layer's merge order)
    assert layers["continuation_jump"]["max_iter"] == CONTINUATION_JUMP_IPOPT["max_iter"]
    assert layers["seeded_start"]["max_cpu_time"] == SEEDED_START_IPOPT["max_cpu_time"]
    assert layers["seeded_start"]["acceptable_tol"] == 1e-5
    # FIT_SOLVE_DEFAULTS itself is never altered by a fit's options
    assert FIT_SOLVE_DEFAULTS["ipopt"]["max_iter"] == 250


def test_a_cohort_timeout_sets_the_ipopt_wall_time_unless_the_user_did():
    opts = {"solve_options": {"ipopt": {"tol": 1e-7}}}
    out = fit_options_with_timeout(opts, 30.0)
    assert out["solve_options"]["ipopt"] == {"tol": 1e-7, "max_wall_time": 30.0}
    assert opts == {"solve_options": {"ipopt": {"tol": 1e-7}}}                  # not altered
    mine = fit_options_with_timeout({"solve_options": {"ipopt": {"max_wall_time": 5.0}}}, 30.0)
    assert mine["solve_options"]["ipopt"]["max_wall_time"] == 5.0
    assert fit_options_with_timeout(opts, None) == opts


def test_each_start_records_the_ipopt_options_its_solves_got(tan_subject, monkeypatch):
    options = dict(model=MODEL, free=FREE, starts=3, identifiability=False, solve_options={"ipopt": USER})
    fit(copy.deepcopy(tan_subject), **options)   # warms the per-process template-gait cache
    ms = importlib.import_module("slipfit.fits.fitting.multistart")
    current = {"start": None}
    got: dict[int, list[dict]] = {}
    real_solver, real_first, real_solve_start = GaitNLP.solver, ms.first_start, ms.solve_start

    def solver(self, warm=False, ipopt=None):
        if current["start"] is not None:
            got.setdefault(current["start"], []).append(dict(ipopt or {}))
        return real_solver(self, warm=warm, ipopt=ipopt)

    def first_start(*args, **kwargs):
        current["start"] = 0
        return real_first(*args, **kwargs)

    def solve_start(*args, index=0, **kwargs):
        current["start"] = index
        return real_solve_start(*args, index=index, **kwargs)

    monkeypatch.setattr(GaitNLP, "solver", solver)
    monkeypatch.setattr(ms, "first_start", first_start)
    monkeypatch.setattr(ms, "solve_start", solve_start)
    res = fit(copy.deepcopy(tan_subject), **options)
    assert res.solved, res.message
    doc = res.to_dict()
    assert len(doc["starts"]) == 3 and set(got) == {0, 1, 2}
    for rec, d in zip(res.starts, doc["starts"]):
        recorded = [e["ipopt"] for e in d["solves"]]
        assert recorded, f"start {rec.index} records no solve"
        # the IPOPT options of every solve the NLP made for this start are recorded, and
        # nothing else is (mesh refinements and homotopy steps inside one recorded solve reuse
        # its options)
        as_set = lambda dicts: {tuple(sorted(x.items())) for x in dicts}  # noqa: E731
        assert as_set(recorded) == as_set(got[rec.index]), (rec.index, d["solves"], got[rec.index])
        assert all(x["max_cpu_time"] == 14.0 or x["max_cpu_time"] in (5.0, 10.0, 1.5) for x in recorded)
        assert all(x["acceptable_tol"] == 1e-5 for x in recorded)
    first = [e for e in doc["starts"][0]["solves"] if e["solve"] == "continuation jump"]
    assert first and first[0]["ipopt"] == doc["config"]["ipopt_layers"]["continuation_jump"]
    seeded = [e for s in doc["starts"][1:] for e in s["solves"] if e["solve"] == "seeded start"]
    assert seeded and all(e["ipopt"] == doc["config"]["ipopt_layers"]["seeded_start"] for e in seeded)


def test_real_walking_defaults_apply_only_without_a_named_model():
    """A subject with GRF curves and no model: tan + Duffing k_nl per leg, the measured stance
    times, step lengths, walking speed and touchdown angles as data (those it has), stance and
    speed weights 10, user weights merged over them; a named model keeps the general defaults;
    a subject without curves never gets them."""
    grf = {leg: {"t": [0.0, 0.2, 0.4, 0.6], "fy": [0.0, 1.1, 1.1, 0.0], "unit": "BW"} for leg in ("R", "L")}
    raw = {"id": "s", "mass_kg": 70.0, "leg_length_m": 1.0, "legs": ["R", "L"], "speed_mps": 1.2,
           "targets": {"stance_time": {"R": 0.6, "L": 0.6}, "step_length": {"R": 0.6, "L": 0.6}},
           "grf": grf}
    s = Subject.from_dict(raw)
    cfg = resolve_config(s, {"weights": {"speed": 3.0}})
    assert cfg.defaults == "real walking" and cfg.model["cop"] == "tan"
    assert set(cfg.free) == {"k", "k_nl", "d", "n_gamma", "td_angle", "apex_speed"}
    assert cfg.targets == ["stance_time", "step_length", "speed"]  # no theta_td in this subject
    assert cfg.weights["stance_time"] == 10.0 and cfg.weights["speed"] == 3.0
    named = resolve_config(s, {"model": "omega2"})
    assert named.defaults is None and named.model["cop"] == "omega2" and "k_nl" not in named.free
    bare = resolve_config(Subject.from_dict({k: v for k, v in raw.items() if k != "grf"}), {})
    assert bare.defaults is None and "k_nl" not in bare.free
