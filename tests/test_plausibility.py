"""The ranges of walking (slipfit.models.plausibility): real and reference walking passes them,
the gaits no walker has do not, and each check computes what it says (by hand here)."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

import slipfit
import slipfit.fits.subjects
from slipfit.fits.subjects.datasets import stroke_cohort
from slipfit.fits.subjects.subject import Subject
from slipfit.models import plausibility as pl
from slipfit.ocp.cases import geyer_2006_case

G = 9.81
STROKE_CSV = Path(slipfit.fits.subjects.__file__).parent / "data" / "stroke_gait.csv"


def levels(findings) -> dict[str, str]:
    return {f.code: f.level for f in findings}


def test_reference_walking_passes():
    """SPEC section 8's Geyer gait (80 kg, l0 = 1 m) in SI, and the 15 stroke subjects."""
    res = slipfit.solve(geyer_2006_case())
    assert res["status"] == "solved"
    si = res["outputs_si"]
    targets = {k: si[k] for k in ("step_length", "single_support", "double_support", "stance_time",
                                  "step_time", "peak_fy", "stride_time", "stride_length", "speed")}
    found = pl.check_subject_targets(targets, mass_kg=80.0, leg_length_m=1.0, speed_mps=si["speed"],
                                     legs=("R", "L"))
    assert found == []
    assert pl.check_scale(80.0, 1.0) == []
    # Table 4.2 as shipped: every check passes but one, the walking speed against the subject's
    # own stride (step lengths over two single and two double supports), which 10 of the 15
    # rows miss by more than 10 % (stroke_09: 0.21 m in 1.31 s is 0.16 m/s, not 0.89; stroke_12:
    # 2.03 m in 1.14 s); computed here from the CSV by hand
    rows = {f"stroke_{int(r['subject']):02d}": r for r in
            csv.DictReader(open(STROKE_CSV, newline="", encoding="utf-8"))}
    n_warned = 0
    for s in stroke_cohort():
        r = {k: float(v) for k, v in rows[s.id].items()}
        length = r["step_length_m_LP_MP"] + r["step_length_m_MP_LP"]
        time_s = (r["single_stance_s_MP"] + r["single_stance_s_LP"] + r["double_stance_s_LP_MP"]
                  + r["double_stance_s_MP_LP"])
        ratio = length / time_s / r["speed_mps"]
        want = [] if 0.9 <= ratio <= 1.1 else ["stride_speed_unusual"]
        assert [w["code"] for w in s.warnings] == want, (s.id, ratio, s.warnings)
        n_warned += bool(want)
        if want:
            assert s.warnings[0]["field"] == "speed_mps" and f"{ratio:.3g} times it" in s.warnings[0]["message"]
    assert n_warned == 10


def test_lift_off_leg_by_hand():
    """A leg 11 % longer at lift-off than l0 is beyond a SLIP leg's reach; 2 % is a push-off;
    an ingested recording is judged by the value its provenance holds."""
    f = pl.check_lift_off_leg({"R": 1.0, "L": 0.92}, 0.9)
    assert levels(f) == {"lift_off_leg_unusual": "warning"}
    assert f[0].field.endswith("lift_off_per_leg_m.R") and "1.11 l0" in f[0].message
    rec = {"mass_kg": 70.0, "leg_length_m": 0.9, "targets": {},
           "provenance": {"leg_length": {"lift_off_per_leg_m": {"L": 1.0}}}}
    assert [x.code for x in pl.check_recording(rec, None)] == ["lift_off_leg_unusual"]
    rec["provenance"]["leg_length"]["lift_off_per_leg_m"] = {"L": 0.91}
    assert pl.check_recording(rec, None) == []


def test_stride_speed_by_hand():
    """speed = stride length / stride time (SPEC sec. 6): the targets' own stride, from whichever
    targets give it, against the walking speed; within 10 % nothing is said."""
    legs = ("R", "L")
    steps = {"step_length": {"R": 0.7, "L": 0.7}}
    # 1.4 m in 2 x (0.4 + 0.1) s = 1.4 m/s
    t = {**steps, "single_support": {"R": 0.4, "L": 0.4}, "double_support": {"R": 0.1, "L": 0.1}}
    assert pl.check_stride_speed(t, 1.4, legs) == []
    assert pl.check_stride_speed(t, 1.45, legs) == []          # 3.4 %: a trial's speed changes
    f = pl.check_stride_speed(t, 0.7, legs)                    # twice the speed
    assert levels(f) == {"stride_speed_unusual": "warning"} and "1.4 m/s" in f[0].message
    assert "2 times it" in f[0].message and "single_support + double_support" in f[0].message
    # the same stride from step times, from cadence (steps/min), and from the stride totals
    assert pl.stride_of_targets({**steps, "step_time": {"R": 0.5, "L": 0.5}}, legs)[:2] == (1.4, 1.0)
    assert pl.stride_of_targets({**steps, "cadence": {"R": 120.0, "L": 120.0}}, legs)[:2] == (1.4, 1.0)
    assert pl.stride_of_targets({"stride_length": 1.4, "stride_time": 1.0}, legs)[:2] == (1.4, 1.0)
    # one leg's value missing: no stride, nothing judged
    assert pl.stride_of_targets({"step_length": {"R": 0.7}, "step_time": {"R": 0.5, "L": 0.5}}, legs) is None
    # through a subject: the warning is kept with the subject, the values are not altered
    s = Subject.from_dict({"id": "x", "mass_kg": 70.0, "leg_length_m": 0.9, "speed_mps": 0.7,
                           "legs": list(legs), "targets": t})
    assert [w["code"] for w in s.warnings] == ["stride_speed_unusual"]
    assert s.speed_mps == 0.7 and s.targets["step_length"] == {"R": 0.7, "L": 0.7}


def test_froude_number_by_hand():
    # Fr = v^2 / (g l0): 1.2 m/s on a 0.9 m leg is 0.163 (walking); 2.5 m/s 0.708 (running range);
    # 3.2 m/s 1.16 (beyond the pendulum limit)
    assert pl.froude(1.2, 0.9) == pytest.approx(1.44 / (G * 0.9))
    assert pl.check_walking_speed(1.2, 0.9) == []
    assert levels(pl.check_walking_speed(2.5, 0.9)) == {"froude_unusual": "warning"}
    assert levels(pl.check_walking_speed(3.2, 0.9)) == {"froude_range": "error"}
    assert levels(pl.check_walking_speed(-1.0, 0.9)) == {"speed_sign": "error"}


def test_step_and_stance_reach():
    l0 = 0.9
    # the geometric limit: two legs of l0 plus one foot of COP travel
    limit = (2 + pl.FOOT_LENGTH) * l0
    assert pl.check_step_length(0.99 * limit, l0, "s")[0].level == "warning"
    assert pl.check_step_length(1.01 * limit, l0, "s")[0].level == "error"
    assert pl.check_step_length(0.7, l0, "s") == []
    # 5 s on one foot at 1.2 m/s carries the COM 6 m = 6.7 leg lengths
    f = pl.check_stance_travel(5.0, 1.2, l0, "targets.single_support.R")
    assert f[0].level == "error" and "6.67 leg lengths" in f[0].message


def test_grf_sign_size_and_units():
    m = 70.0
    bw = m * G
    hump = [0.0, 0.5, 1.1, 0.8, 1.1, 0.4, 0.0]
    curve = lambda vals, unit: {"t": [0.1 * i for i in range(7)], "fy": vals, "unit": unit}
    assert pl.check_grf_curve(curve([bw * v for v in hump], "N"), m, "grf.R") == []
    assert pl.check_grf_curve(curve(hump, "BW"), m, "grf.R") == []
    assert levels(pl.check_grf_curve(curve([-bw * v for v in hump], "N"), m, "grf.R")) == {"grf_sign": "error"}
    assert levels(pl.check_grf_curve(curve([5 * bw * v for v in hump], "N"), m, "grf.R")) == \
        {"peak_fy_range": "error"}
    assert levels(pl.check_grf_curve(curve([1.8 * bw * v / 1.1 for v in hump], "N"), m, "grf.R")) == \
        {"peak_fy_unusual": "warning"}
    confused = pl.check_grf_curve(curve([bw * v for v in hump], "BW"), m, "grf.R")
    assert levels(confused) == {"grf_unit": "error"}
    assert "1.1 BW" in confused[0].message and 'unit "N"' in confused[0].message
    assert levels(pl.check_grf_curve(curve(hump, "N"), m, "grf.R")) == {"grf_unit": "error"}


def test_belt_speed_and_treadmill_recordings():
    assert levels(pl.check_belt_speed(-1.0)) == {"belt_speed_sign": "error"}
    assert levels(pl.check_belt_speed(50.0)) == {"belt_speed_range": "error"}
    assert pl.check_belt_speed(1.2) == []
    # a treadmill recording read as overground: the COP runs backwards under the feet at the belt
    # speed (-0.7 m in a 0.6 s stance at 1.2 m/s) and the feet land where the other one did
    cop, steps = {"R": -0.7 + 0.25, "L": -0.7 + 0.25}, {"R": 1e-4, "L": -5e-5}
    found = pl.check_cop_travel(cop, steps, 0.9, None)
    assert levels(found) == {"treadmill_without_belt_speed": "error"}
    assert "--belt-speed" in found[0].message
    assert pl.check_cop_travel({"R": 0.25, "L": 0.24}, {"R": 0.65, "L": 0.66}, 0.9, 1.2) == []
    assert levels(pl.check_cop_travel({"R": -0.1, "L": 0.2}, {"R": 0.6, "L": 0.6}, 0.9, 1.2)) == \
        {"cop_backwards": "warning"}


def test_subject_errors_are_raised_and_warnings_kept():
    s = stroke_cohort()[0].to_dict()
    s["speed_mps"] = 2.6        # Fr = 0.64 for 1.08 m: a warning; and 2.2 times its own stride
    assert [w["code"] for w in Subject.from_dict(s).warnings] == ["froude_unusual", "stride_speed_unusual"]
    s["speed_mps"] = 4.0        # Fr = 1.51: refused
    with pytest.raises(pl.PlausibilityError, match=r"speed_mps = 4 m/s is Froude number"):
        Subject.from_dict(s)
    s = stroke_cohort()[0].to_dict()
    s["targets"]["single_support"]["MP"] = 2.0
    s["targets"]["stance_time"] = {"MP": 1.5, "LP": 0.8}
    with pytest.raises(ValueError, match="single_support.MP = 2 s is not shorter than"):
        Subject.from_dict(s)


def test_fit_limits_lie_inside_the_warning_limits_and_are_the_fit_defaults():
    """One record per quantity, two levels: a fitted gait inside a range's fit limits never gets
    that range's warning, and the fit option ``plausibility`` defaults to those limits."""
    from slipfit.fits.fitting.plausibility import PlausibilityOptions
    from slipfit.models.laws import TOUCHDOWN_LAWS

    with_fit = [r for r in vars(pl).values() if isinstance(r, pl.Range)
                and (r.fit_below is not None or r.fit_above is not None)]
    assert {r.name for r in with_fit} >= {"own_stance_fy", "cop_travel", "td_angle", "com_excursion_m"}
    for r in with_fit:
        for v in (r.fit_below, r.fit_above):
            if v is not None:
                assert r.level(v) is None, (r.name, v)
        if r.fit_below is not None and r.fit_above is not None:
            assert r.fit_below < r.fit_above
    d = PlausibilityOptions()
    assert d.fy_single_support_min == pl.OWN_STANCE_FY_BW.fit_below
    assert d.com_excursion_max_m == pl.COM_EXCURSION_M.fit_above
    assert (pl.TD_ANGLE_RAD.fit_below, pl.TD_ANGLE_RAD.fit_above) == \
        tuple(TOUCHDOWN_LAWS["angle"].plausible["td_angle"])
    # a fitted gait's COM excursion at the fit bound, for any adult leg, is no bounce warning
    for leg_m in (0.7, 0.9, 1.1):
        assert pl.COM_EXCURSION_L0.level(pl.COM_EXCURSION_M.fit_above / leg_m) is None
