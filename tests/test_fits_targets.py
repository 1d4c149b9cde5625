"""The target tables (fits/subjects/targets.py) against the models layer's output table and
units, and the value ranges a Subject enforces with them."""
from __future__ import annotations

import copy

import pytest

from slipfit.fits.subjects.subject import Subject
from slipfit.fits.subjects.targets import (CURVE_AXES, CURVE_FIELDS, GRF_UNITS, NONNEGATIVE_TARGETS,
                                           PERCENT_TARGETS, POSITIVE_TARGETS, POWER_UNITS,
                                           TARGET_KINDS, TARGET_SI_UNITS)
from slipfit.models.outputs import OUTPUT_KINDS, output_unit

BASE = {"id": "t", "mass_kg": 70.0, "leg_length_m": 1.0, "legs": ["R", "L"],
        "targets": {"step_length": {"R": 0.6, "L": 0.6}}}


def test_every_model_output_is_a_target_with_the_models_si_unit():
    for name, (kind, per_leg) in OUTPUT_KINDS.items():
        assert TARGET_KINDS[name] == (kind, per_leg)
        assert TARGET_SI_UNITS[name] == output_unit(name, True), name
    assert TARGET_KINDS["cadence"] == ("cadence", True) and TARGET_SI_UNITS["cadence"] == "steps/min"
    for group in (POSITIVE_TARGETS, PERCENT_TARGETS, NONNEGATIVE_TARGETS):
        assert group <= set(TARGET_KINDS)
    assert not (POSITIVE_TARGETS & PERCENT_TARGETS) and not (POSITIVE_TARGETS & NONNEGATIVE_TARGETS)


@pytest.mark.parametrize("name, value, ok", [
    ("step_length", 0.0, False), ("step_length", 0.5, True), ("cadence", -3.0, False),
    ("single_support_pct", 100.5, False), ("single_support_pct", 40.0, True),
    ("com_excursion", -0.01, False), ("com_excursion", 0.0, True)])
def test_the_subject_enforces_the_value_ranges(name, value, ok):
    raw = copy.deepcopy(BASE)
    raw["targets"][name] = {"R": value, "L": value} if TARGET_KINDS[name][1] else value
    if ok:
        assert name in Subject.from_dict(raw).targets
    else:
        with pytest.raises(ValueError, match=f"targets.{name}"):
            Subject.from_dict(raw)


def test_curve_units_axes_and_fields_are_the_ones_a_subject_accepts():
    for kind, units in (("grf", GRF_UNITS), ("power", POWER_UNITS)):
        field = CURVE_FIELDS[kind][-1]
        for unit in units:
            for axis in CURVE_AXES:
                raw = copy.deepcopy(BASE)
                t = [0.0, 0.2, 0.4] if axis == "time" else [0.0, 30.0, 60.0]
                # a walking stance's size in that unit (GRF: 1.1 BW; plausibility checks it)
                peak = {"N": 1.1 * 9.81 * BASE["mass_kg"], "BW": 1.1}.get(unit, 1.0)
                raw[kind] = {"R": {"t": t, field: [0.0, peak, 0.0], "unit": unit, "axis": axis}}
                assert Subject.from_dict(raw)
        raw = copy.deepcopy(BASE)
        raw[kind] = {"R": {"t": [0.0, 0.2, 0.4], field: [0.0, 1.0, 0.0], "unit": "furlong"}}
        with pytest.raises(ValueError, match="unit"):
            Subject.from_dict(raw)
