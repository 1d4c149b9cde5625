"""The shipped JSON Schemas: valid draft 2020-12, equal to what the registries generate, naming
exactly the registries' laws, parameters, targets and options, and accepting every input the
package itself ships (built-in cases, the stroke cohort)."""
from __future__ import annotations

import dataclasses
import json

import jsonschema
import numpy as np
import pytest

from slipfit import schemagen
from slipfit.fits.fitting.options import OPTION_NAMES
from slipfit.fits.subjects.datasets import stroke_cohort
from slipfit.fits.subjects.subject import Subject
from slipfit.fits.subjects.targets import CURVE_FIELDS, GRF_UNITS, TARGET_KINDS
from slipfit.models.case import APEX_KEYS
from slipfit.models.laws import LAW_DATA, cop_profile_from_samples
from slipfit.models.outputs import OUTPUTS
from slipfit.models.params import COP_LAWS, PARAM_NAMES, PARAM_SPECS, TOUCHDOWN_LAWS, Params
from slipfit.models.schema import SCHEMA_NAMES, InputError, load_schema, schema_path, validate
from slipfit.ocp.cases import ALL_CASES
from slipfit.ocp.solve import SolveOptions


@pytest.mark.parametrize("name", SCHEMA_NAMES)
def test_shipped_schema_equals_the_generated_one(name):
    assert schema_path(name).read_text(encoding="utf-8") == schemagen.text(schemagen.generate(name)), \
        f"{name}.schema.json is out of date: run python -m slipfit.schemagen"


@pytest.mark.parametrize("name", SCHEMA_NAMES)
def test_schemas_are_valid_draft_2020_12(name):
    schema = load_schema(name)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)


def test_schemas_name_the_registries():
    case = load_schema("case")["properties"]
    assert case["model"]["properties"]["cop"]["enum"] == list(COP_LAWS)
    assert case["model"]["properties"]["touchdown"]["enum"] == list(TOUCHDOWN_LAWS)
    assert list(case["params"]["properties"]) == list(PARAM_NAMES) + list(LAW_DATA)
    assert list(case["apex"]["properties"]) == list(APEX_KEYS)
    subject = load_schema("subject")["properties"]
    init = [f.name for f in dataclasses.fields(Subject) if f.init]
    assert sorted(subject) == sorted(init)
    assert list(subject["targets"]["properties"]) == [o.name for o in OUTPUTS.values() if o.target]
    assert set(TARGET_KINDS) == set(subject["targets"]["properties"])
    assert subject["grf"]["additionalProperties"]["properties"]["unit"]["enum"] == list(GRF_UNITS)
    assert set(CURVE_FIELDS["grf"]) <= set(subject["grf"]["additionalProperties"]["properties"])
    assert list(load_schema("fit_options")["properties"]) == list(OPTION_NAMES)
    assert list(load_schema("solve_options")["properties"]) == [f.name for f in dataclasses.fields(SolveOptions)]


def test_the_packages_own_inputs_validate():
    for name, make in ALL_CASES.items():
        validate(make(), "case")
    for s in stroke_cohort():
        validate(s.to_dict(), "subject")
        validate(json.loads(json.dumps(s.to_dict())), "subject")


def test_python_values_are_accepted_as_json_would_be():
    validate({"model": {"legs": ("R", "L")}, "params": {"k": np.float64(20.0), "td_angle": np.int64(0)},
              "apex_speed": np.float32(0.3)}, "case")
    s = stroke_cohort()[0].to_dict()
    s["grf"] = {"MP": {"t": np.linspace(0, 0.6, 5), "fy": np.linspace(0, 700, 5), "unit": "N"}}
    validate(s, "subject")
    with pytest.raises(InputError, match=r"grf\.MP\.t\[1\] = 'x' must be a number"):
        s["grf"]["MP"]["t"] = [0.0, "x"]
        validate(s, "subject")


def test_an_error_names_its_path():
    with pytest.raises(InputError) as exc:
        validate({"params": {"k": {"R": 20.0, "L": True}}}, "case")
    assert exc.value.path == "params.k.L" and str(exc.value).startswith("params.k.L = True must be")
    validate({"n_intervals": 8}, "solve_options", where="solve_options")
    with pytest.raises(InputError) as exc:
        validate({"degree": "three"}, "solve_options", where="solve_options")
    assert exc.value.path == "solve_options.degree"


@pytest.mark.parametrize("cop", [name for name, law in COP_LAWS.items() if law.data is not None])
def test_a_laws_data_field_validates_in_every_form_the_law_takes(cop):
    """The schema accepts what the law's own parser takes (one value, per leg, samples) and
    refuses, with the field's path, what the parser refuses for its shape."""
    data = COP_LAWS[cop].data
    leg = {n: s.default for n, s in PARAM_SPECS.items()}
    one = data.example(leg)
    forms = [one, {"R": one, "L": data.example({**leg, "td_angle": 0.9 * leg["td_angle"]})}]
    if cop == "measured":  # samples of a heel-to-toe roll, as an ingested subject gives them
        phi = np.linspace(0.0, 0.7, 40)
        forms.append(cop_profile_from_samples(phi, 0.25 * (1 - np.cos(np.pi * phi / 0.7)) / 2))
    for raw in forms:
        case = {"model": {"cop": cop, "legs": ["R", "L"]}, "params": {data.name: raw}}
        validate(case, "case")
        Params.from_dict(case["params"], ("R", "L"))   # and the law's parser takes it too
    with pytest.raises(InputError) as exc:
        validate({"model": {"cop": cop}, "params": {data.name: [1, 2]}}, "case")
    assert exc.value.path == f"params.{data.name}"
    with pytest.raises(InputError) as exc:
        validate({"model": {"cop": cop}, "params": {data.name: {"R": {"phi": [0, 1]}, "L": one}}}, "case")
    assert exc.value.path.startswith(f"params.{data.name}.R")


def test_a_law_a_user_registers_is_valid_input_at_once():
    """The shipped schema lists the built-in laws; validation reads the live registries."""
    from dataclasses import replace

    from slipfit.models.laws import OMEGA2, register_cop_law, unregister_cop_law

    law = replace(OMEGA2, name="omega2_schema_test", params=(replace(PARAM_SPECS["mu"], name="mu_st"),),
                  stance_params=("mu_st",), easy_values={}, template_values={}, example_values={},
                  walking_box={}, fit_start={}, plausible={})
    case = {"model": {"cop": law.name}, "params": {"mu_st": 0.1}, "free": ["mu_st.R"]}
    with pytest.raises(InputError):
        validate(case, "case")
    register_cop_law(law)
    try:
        assert law.name not in load_schema("case")["properties"]["model"]["properties"]["cop"]["enum"]
        validate(case, "case")
    finally:
        unregister_cop_law(law.name)
    with pytest.raises(InputError, match="mu_st"):
        validate(case, "case")


_VALIDATE = """
import json, sys
from slipfit.models.schema import InputError, validate
try:
    validate(json.loads(sys.argv[1]), "case")
    print("valid", "jsonschema" in sys.modules)
except InputError as exc:
    print("invalid", "jsonschema" in sys.modules, exc)
"""


def _validate_in_new_process(doc, cache) -> list[str]:
    import os
    import subprocess
    import sys

    env = {**os.environ, "SLIPFIT_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", _VALIDATE, json.dumps(doc)], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.split(maxsplit=2)


def test_valid_documents_are_remembered_across_processes(tmp_path):
    """A CASE found valid once is not validated again by a new process (jsonschema is not even
    imported); an invalid one is refused with its line every time; a changed document, or a
    disabled cache, is validated afresh."""
    cache = tmp_path / "cache"
    case = json.loads(json.dumps(ALL_CASES["geyer_2006"]()))
    assert _validate_in_new_process(case, cache) == ["valid", "True"]
    assert len(list((cache / "valid").iterdir())) == 1
    assert _validate_in_new_process(case, cache) == ["valid", "False"]
    bad = {**case, "subject": {**case.get("subject", {}), "mass_kg": "abc"}}
    for _ in range(2):
        verdict, imported, message = _validate_in_new_process(bad, cache)
        assert (verdict, imported) == ("invalid", "True") and "subject.mass_kg" in message
    assert len(list((cache / "valid").iterdir())) == 1
    changed = {**case, "subject": {**case.get("subject", {}), "mass_kg": 81.0}}
    assert _validate_in_new_process(changed, cache) == ["valid", "True"]
    for _ in range(2):  # SLIPFIT_CACHE_DIR=off: validated (jsonschema imported) every time
        assert _validate_in_new_process(case, "off") == ["valid", "True"]
