"""Honest degrees of freedom (issue 12): free quantities, those periodicity fixes, the number of
independent data (targets that are functions of other targets add nothing), the warning."""
from __future__ import annotations

import pytest

from slipfit.fits.cohort.variants import subject_options
from slipfit.fits.fitting.dof import degrees_of_freedom, target_rank
from slipfit.fits.fitting.fit import _free_vars
from slipfit.fits.fitting.objective import FitObjective
from slipfit.fits.fitting.options import resolve_config
from slipfit.fits.subjects.datasets import stroke_cohort
from slipfit.models.params import ModelConfig, Params

LEGS = ["MP", "LP"]


def _dof(subject, options, **objective_kw):
    cfg = resolve_config(subject, options)
    config = ModelConfig.from_dict(cfg.model)
    params = Params.from_dict(cfg.params, config.legs, symmetric=config.symmetric)
    free = _free_vars(cfg, config, params)
    obj = FitObjective.from_subject(subject, cfg.weights, cfg.targets,
                                    walking_speed=objective_kw.get("walking_speed", cfg.walking_speed))
    return degrees_of_freedom(config, [f.label for f in free], cfg.free, obj)


def test_walking_speed_and_cadence_are_functions_of_steps_and_supports():
    """speed = stride length / stride time and cadence = 60 / (single + double support): given
    the four supports and both steps they add no datum (asymmetric stride: 6 independent)."""
    six = [(n, leg) for n in ("step_length", "single_support", "double_support") for leg in LEGS]
    assert target_rank(six, LEGS, False)[0] == 6
    n, dep = target_rank(six + [("speed", None), ("cadence", "MP"), ("cadence", "LP")], LEGS, False)
    assert n == 6 and set(dep) == {"speed", "cadence.MP", "cadence.LP"}
    # alone, the speed is one datum; the touchdown angles are two more
    assert target_rank([("speed", None)], LEGS, False)[0] == 1
    assert target_rank(six + [("theta_td", leg) for leg in LEGS], LEGS, False)[0] == 8
    # a symmetric gait: one step length, one single and one double support
    assert target_rank(six, LEGS, True)[0] == 3


def test_stroke_default_is_overdetermined_and_six_targets_alone_are_not():
    """The thesis' six targets for k, mu, theta_td per leg + the apex speed (which periodicity
    fixes) are a square system: warned.  The stroke default adds the measured touchdown angles
    and the walking speed: 8 independent data for 6 effective unknowns."""
    s = stroke_cohort()[0]
    opts = subject_options(s, "omega2", starts=1)
    d = _dof(s, opts)
    assert d["fixed_by_periodicity"] == ["apex_speed"]
    assert d["n_effective_unknowns"] == 6 and d["n_data"] == 8
    assert d["overdetermined"] and d["warning"] is None
    square = _dof(s, dict(opts, targets=["step_length", "single_support", "double_support"]),
                  walking_speed="off")
    assert square["n_data"] == 6 and square["n_effective_unknowns"] == 6
    assert not square["overdetermined"]
    assert "not over-determined" in square["warning"] and "6 independent data" in square["warning"]
