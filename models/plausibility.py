"""Physical ranges of human walking, and the checks of inputs and fitted gaits against them.

Every range the package judges data or results by is a :class:`Range` here, with the reason or
source of its numbers; nothing else in the package writes these numbers.  A value beyond a
range's ``error`` limits is impossible for walking (or certainly a unit or sign mistake) and is
refused as invalid input; beyond its ``warn`` limits it is unusual and is reported as a named
warning (:class:`Finding` with a ``code``) in the result.  A range of a fitted gait also has
``fit`` limits, tighter than its warnings: what a plausible fit respects, the defaults of the fit
option ``plausibility`` (:mod:`slipfit.fits.fitting.plausibility`: margins on every fit, NLP
constraints on request).  So one record says, for example, that a leg below 0.5 BW in its own
single support is outside what a fit should accept and below 0.3 BW certainly unloaded.

Checks
------
:func:`check_scale`          body mass and leg length (a CASE's ``subject``, a SUBJECT);
                             :func:`check_body_mass`, :func:`check_leg_length` one each
:func:`check_walking_speed`  walking speed against the leg length (Froude number)
:func:`check_step_length`    step length against the leg length
:func:`check_stance_travel`  a stance, single support or step time against speed and leg length
:func:`check_stride_speed`   the walking speed against the same targets' stride length / stride time
:func:`check_grf_curve`      a GRF curve against body weight (sign, size, N vs BW confusion)
:func:`check_peak_force`     a peak vertical force target against body weight
:func:`check_belt_speed`     a treadmill belt speed (sign, size)
:func:`check_cop_travel`     a recording's COP travel and step lengths (a treadmill recording
                             read without its belt speed)
:func:`check_lift_off_leg`   a recording's leg length at lift-off against l0 (push-off beyond
                             what a SLIP leg of one rest length reaches)
:func:`check_recording`      all of the above on an ingested recording
:func:`check_subject_targets` a subject's targets (speed, steps, times, peak force)
:func:`check_gait_outputs`   a fitted gait's outputs (COP travel, touchdown angles, COM bounce)

:func:`raise_errors` raises the first error as one line (:class:`PlausibilityError`, a
ValueError) and returns the warnings as ``[{"code", "field", "message"}]``.

Notation: l0 leg length (m), g = 9.81 m/s^2, BW = body weight m g (N), Fr = v^2 / (g l0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .laws import FOOT_LENGTH as _LAW_FOOT_LENGTH
from .laws import TOUCHDOWN_LAWS
from .schema import InputError
from .units import G


@dataclass(frozen=True)
class Range:
    """A physical range: ``error_*`` limits (impossible, refused) and ``warn_*`` limits (unusual).

    Attributes
    ----------
    name : str
        Short name (the warning codes are derived from it).
    unit : str
        Unit of the limits.
    error_below, warn_below, warn_above, error_above : float or None
        The limits (None: no limit on that side).
    source : str
        Where the numbers come from.
    fit_below, fit_above : float or None
        A fitted gait's plausibility bounds (the fit option ``plausibility``'s defaults), inside
        the warning limits; None: no such bound.
    """

    name: str
    unit: str
    error_below: float | None
    warn_below: float | None
    warn_above: float | None
    error_above: float | None
    source: str
    fit_below: float | None = None
    fit_above: float | None = None

    def level(self, value: float) -> str | None:
        """``"error"``, ``"warning"`` or None for ``value``."""
        if (self.error_below is not None and value < self.error_below) or (
                self.error_above is not None and value > self.error_above):
            return "error"
        if (self.warn_below is not None and value < self.warn_below) or (
                self.warn_above is not None and value > self.warn_above):
            return "warning"
        return None

    def bounds(self, level: str) -> str:
        """Where a value of ``level`` ("error" or "warning") lies, in words ("outside 0.25-1.5 m",
        "above 2.3 l0")."""
        lo, hi = ((self.error_below, self.error_above) if level == "error"
                  else (self.warn_below, self.warn_above))
        u = f" {self.unit}" if self.unit else ""
        if lo is not None and hi is not None:
            return f"outside {lo:.3g}-{hi:.3g}{u}"
        return f"above {hi:.3g}{u}" if hi is not None else f"below {lo:.3g}{u}"


#: Length of the foot per leg length (the COP's travel under one foot), the number the NLP's
#: plausibility constraints use (:data:`slipfit.models.laws.FOOT_LENGTH`).  A human foot is
#: 0.152 of body height, the leg (hip to floor) 0.530 (Winter 2009, Biomechanics and Motor
#: Control of Human Movement, segment lengths): 0.29 l0, rounded to 0.3 l0.
FOOT_LENGTH = _LAW_FOOT_LENGTH

LEG_LENGTH_M = Range(
    "leg_length", "m", 0.25, 0.6, 1.2, 1.5,
    "leg length (greater trochanter to floor) is 0.53 x body height (Winter 2009); people who "
    "walk are ~0.5-2.5 m tall (0.25-1.3 m legs, 1.5 m as the upper error limit), adults "
    "1.5-2.1 m (warnings outside 0.6-1.2 m)")
BODY_MASS_KG = Range(
    "body_mass", "kg", 5.0, 30.0, 200.0, 400.0,
    "a toddler who walks weighs ~10 kg; adults outside 30-200 kg are rare (warning); outside "
    "5-400 kg the number is not a human body mass (likely a unit mistake, e.g. lb or g)")
FROUDE = Range(
    "froude", "", None, None, 0.5, 1.0,
    "walking as an inverted pendulum needs the centripetal acceleration v^2/l0 at mid-stance "
    "below g, so Fr = v^2/(g l0) < 1 (Alexander 1989, Physiol. Rev. 69:1199); humans change to "
    "running at Fr ~ 0.5 (Alexander 1989; Kram, Domingo & Ferris 1997, J. Exp. Biol. 200:821)")
STEP_LENGTH_L0 = Range(
    "step_length", "l0", None, None, 1.5, 2.0 + FOOT_LENGTH,
    "at the leading leg's touchdown the trailing leg is still on the ground, so the two COPs "
    "are at most 2 l0 apart; the heel-to-heel step adds the trailing foot's COP travel (at most "
    "a foot, FOOT_LENGTH); steps above 1.5 l0 exceed the stride-length relation lambda = "
    "2.3 Fr^0.3 (Alexander 1989) even at Fr = 1")
STANCE_TRAVEL_L0 = Range(
    "stance_travel", "l0", None, None, 2.0, 3.0,
    "while a leg is on the ground the COM moves at most the leg's reach, 2 l0, plus the foot's "
    "COP travel; the stride-mean speed times a stance (or single support, or step) time "
    "estimates that distance, allowed 50 % over 2 l0 for speed changes within the stride "
    "before it is refused")
STRIDE_SPEED_RATIO = Range(
    "stride_speed", "", None, 0.9, 1.1, None,
    "the walking speed of a periodic gait IS its stride length / stride time (SPEC sec. 6); a "
    "trial's mean speed and one stride's ratio differ only by the speed changes within the "
    "trial, a few per cent (the six Schreiber & Moissenet 2019 trials as ingested: 0.5-2.9 %, "
    "e.g. 2014001_C5's pelvis markers 2.19 m/s, its stride 2.13 m/s); beyond 10 % the numbers "
    "cannot describe one gait (a typing or unit slip, values from different trials), no "
    "model can fit them all, and a fit's errors and held-out predictions carry the "
    "contradiction")
LIFT_OFF_LEG_L0 = Range(
    "lift_off_leg", "l0", None, None, 1.05, None,
    "a SLIP leg lifts off at its rest length l0 (SPEC sec. 3), the COM-to-COP distance at "
    "touchdown (eq. 4.1); a human leg is longer at lift-off after its push-off: 1.01-1.02 l0 in "
    "five of the six Schreiber & Moissenet 2019 trials, 1.056 l0 in the fastest (2014001_C5, "
    "2.19 m/s); beyond 5 % the stance carries the COM further than a leg of one rest length "
    "reaches with the measured angles and COP travel, and a fit comes out slow or short-stepped")
PEAK_FY_BW = Range(
    "peak_fy", "BW", 0.0, 0.5, 1.6, 3.0,
    "walking vertical GRF peaks at 1.0-1.3 BW per leg (Winter 2009; Chien et al., the thesis' heeled-gait data), "
    "running at 2-3 BW (Cavanagh & Lafortune 1980, J. Biomech. 13:397); a stance peak below "
    "0.5 BW leaves the leg unloaded, above 3 BW it is not walking; at or below 0 the ground "
    "would pull")
PEAK_FX_BW = Range(
    "peak_fx", "BW", None, None, 0.5, 1.5,
    "walking fore-aft GRF peaks at 0.15-0.3 BW (Winter 2009); above 1.5 BW it is not walking")
BELT_SPEED_MPS = Range(
    "belt_speed", "m/s", 0.0, 0.05, None, math.sqrt(G * LEG_LENGTH_M.error_above),
    "a treadmill belt runs backwards under a forward walker at the walking speed: a positive "
    "number; above sqrt(g x 1.5 m) = 3.8 m/s no human leg can walk (Fr > 1, see FROUDE); "
    "below 0.05 m/s it is hardly moving")
COP_TRAVEL_M = Range(
    "cop_travel", "m", -0.05, 0.0, None, None,
    "under a foot on the ground the COP moves from heel to toe, forwards (Perry & Burnfield "
    "2010, Gait Analysis); backwards travel beyond 5 cm is the belt of a treadmill moving the "
    "foot (a recording read without its belt speed), or a sign error")


@dataclass(frozen=True)
class Finding:
    """One result of a check: an error (refused) or a named warning."""

    code: str
    level: str
    field: str
    message: str

    def to_dict(self) -> dict[str, str]:
        return {"code": self.code, "field": self.field, "message": self.message}


class PlausibilityError(InputError):
    """Input no walking gait can have (a ValueError with one line naming the field and value)."""

    def __init__(self, finding: Finding, more: int = 0) -> None:
        super().__init__(finding.message + (f" (and {more} more problem(s))" if more else ""),
                         finding.field)
        self.finding = finding


def warning_text(warnings: Iterable[Mapping[str, str]]) -> str:
    """``"[code] message; [code] message"``: warnings (``Finding.to_dict()``) as one line, the form
    ingested subjects keep in ``provenance.warnings`` and every listing prints."""
    return "; ".join(f"[{w['code']}] {w['message']}" for w in warnings)


def raise_errors(findings: Iterable[Finding]) -> list[dict[str, str]]:
    """Raise the first error of ``findings`` (:class:`PlausibilityError`); return the warnings
    as ``[{"code", "field", "message"}]``."""
    findings = list(findings)
    errors = [f for f in findings if f.level == "error"]
    if errors:
        raise PlausibilityError(errors[0], len(errors) - 1)
    return [f.to_dict() for f in findings if f.level == "warning"]


def warning_code(rng: Range) -> str:
    """The code of the warning a value beyond ``rng``'s warning limits gets."""
    return f"{rng.name}_unusual"


def _judge(rng: Range, value: float, field: str, what: str, detail: str = "",
           verdict: str | None = None) -> list[Finding]:
    level = rng.level(value)
    if level is None:
        return []
    limits = rng.bounds(level)
    verdict = verdict or ("no walking gait can have it" if level == "error" else "unusual for walking")
    code = f"{rng.name}_range" if level == "error" else warning_code(rng)
    return [Finding(code, level, field,
                    f"{what}{detail}: {limits} ({verdict}; see slipfit.models.plausibility."
                    f"{_const_name(rng)})")]


def _const_name(rng: Range) -> str:
    for name, value in globals().items():
        if value is rng:
            return name
    return rng.name  # pragma: no cover


def _where(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


# ---------------------------------------------------------------------------------- checks
def check_body_mass(mass_kg: float, field: str = "mass_kg") -> list[Finding]:
    """A body mass (kg) against :data:`BODY_MASS_KG`."""
    return _judge(BODY_MASS_KG, mass_kg, field, f"{field} = {mass_kg:g} kg")


def check_leg_length(leg_length_m: float, field: str = "leg_length_m") -> list[Finding]:
    """A leg length (m) against :data:`LEG_LENGTH_M`."""
    return _judge(LEG_LENGTH_M, leg_length_m, field, f"{field} = {leg_length_m:g} m")


def check_scale(mass_kg: float, leg_length_m: float, prefix: str = "") -> list[Finding]:
    """Body mass (kg) and leg length (m) against :data:`BODY_MASS_KG` and :data:`LEG_LENGTH_M`."""
    return (check_body_mass(mass_kg, _where(prefix, "mass_kg"))
            + check_leg_length(leg_length_m, _where(prefix, "leg_length_m")))


def froude(speed_mps: float, leg_length_m: float) -> float:
    """Froude number v^2 / (g l0)."""
    return speed_mps ** 2 / (G * leg_length_m)


def check_walking_speed(speed_mps: float, leg_length_m: float, field: str = "speed_mps") -> list[Finding]:
    """A walking speed (m/s) against :data:`FROUDE` with the leg length (m)."""
    if speed_mps <= 0:
        return [Finding("speed_sign", "error", field,
                        f"{field} = {speed_mps:g} m/s: a walking speed is positive (forward)")]
    fr = froude(speed_mps, leg_length_m)
    return _judge(FROUDE, fr, field, f"{field} = {speed_mps:g} m/s",
                  f" is Froude number v^2/(g l0) = {fr:.3g} with l0 = {leg_length_m:g} m")


def check_step_length(step_m: float, leg_length_m: float, field: str) -> list[Finding]:
    """A step length (m) against :data:`STEP_LENGTH_L0` (per leg length)."""
    r = step_m / leg_length_m
    return _judge(STEP_LENGTH_L0, r, field, f"{field} = {step_m:g} m",
                  f" is {r:.3g} leg lengths (l0 = {leg_length_m:g} m)")


def check_stance_travel(time_s: float, speed_mps: float, leg_length_m: float, field: str) -> list[Finding]:
    """A time on one foot (stance, single support) or a step time (s) against
    :data:`STANCE_TRAVEL_L0`: the COM's travel at the walking speed in that time."""
    d = time_s * speed_mps / leg_length_m
    return _judge(STANCE_TRAVEL_L0, d, field, f"{field} = {time_s:g} s",
                  f" at the walking speed {speed_mps:g} m/s carries the COM {d:.3g} leg lengths "
                  f"(l0 = {leg_length_m:g} m)")


#: Warnings that say a subject's data contradict each other (no gait can match them all).
CONTRADICTION_WARNINGS = (warning_code(STRIDE_SPEED_RATIO),)
#: Warnings that say a recording is beyond what the model can reach (a fit must miss somewhere).
REACH_WARNINGS = (warning_code(LIFT_OFF_LEG_L0),)


def stride_of_targets(targets: dict[str, Any], legs: Sequence[str]) -> tuple[float, float, str] | None:
    """Stride length (m) and stride time (s) of a subject's targets, and the targets they came
    from, or None when the targets do not give both.  Length: ``stride_length``, else the two
    legs' ``step_length``; time: ``stride_time``, else the two legs' ``step_time``, else their
    ``single_support`` and ``double_support`` (a stride is two single and two double supports,
    SPEC sec. 3), else their ``cadence`` (steps/min: a step lasts 60 / cadence s)."""

    def both(name: str) -> list[float] | None:
        v = targets.get(name)
        if not isinstance(v, dict) or not all(isinstance(v.get(leg), (int, float))
                                              and not isinstance(v.get(leg), bool) for leg in legs):
            return None
        return [float(v[leg]) for leg in legs]

    def total(name: str) -> float | None:
        v = targets.get(name)
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None

    length, src_l = total("stride_length"), "stride_length"
    if length is None and both("step_length") is not None:
        length, src_l = sum(both("step_length")), "step_length"
    time_s, src_t = total("stride_time"), "stride_time"
    if time_s is None and both("step_time") is not None:
        time_s, src_t = sum(both("step_time")), "step_time"
    if time_s is None and both("single_support") is not None and both("double_support") is not None:
        time_s = sum(both("single_support")) + sum(both("double_support"))
        src_t = "single_support + double_support"
    if time_s is None and both("cadence") is not None and all(c > 0 for c in both("cadence")):
        time_s, src_t = sum(60.0 / c for c in both("cadence")), "60 / cadence"
    if length is None or time_s is None or time_s <= 0:
        return None
    return length, time_s, f"{src_l}; {src_t}"


def check_stride_speed(targets: dict[str, Any], speed_mps: float, legs: Sequence[str],
                       field: str = "speed_mps") -> list[Finding]:
    """A walking speed (m/s) against the stride length / stride time of the same targets
    (:func:`stride_of_targets`), by :data:`STRIDE_SPEED_RATIO`: the ratio of the two speeds."""
    stride = stride_of_targets(targets, legs)
    if stride is None or speed_mps <= 0:
        return []
    length, time_s, src = stride
    v = length / time_s
    return _judge(STRIDE_SPEED_RATIO, v / speed_mps, field, f"{field} = {speed_mps:g} m/s",
                  f" but the targets' stride length / stride time is {length:.3g} m / "
                  f"{time_s:.3g} s = {v:.3g} m/s (from {src}), {v / speed_mps:.3g} times it",
                  "these values cannot all describe one gait")


def check_lift_off_leg(lift_off_m: dict[str, float], leg_length_m: float) -> list[Finding]:
    """Each foot's COM-to-COP distance at lift-off (m) against :data:`LIFT_OFF_LEG_L0`."""
    out: list[Finding] = []
    for foot, v in lift_off_m.items():
        if isinstance(v, (int, float)) and math.isfinite(v):
            field = f"provenance.leg_length.lift_off_per_leg_m.{foot}"
            out += _judge(LIFT_OFF_LEG_L0, v / leg_length_m, field,
                          f"the leg of {foot} at lift-off is {v:.3g} m", f" = {v / leg_length_m:.3g} "
                          f"l0 (l0 = {leg_length_m:.3g} m at touchdown, eq. 4.1)",
                          "a SLIP leg lifts off at l0: this stance's COM travel is beyond the "
                          "model's reach at the measured angles")
    return out


def check_peak_force(peak_n: float, mass_kg: float, field: str, component: str = "fy") -> list[Finding]:
    """A peak force (N) of one stance against :data:`PEAK_FY_BW` (or :data:`PEAK_FX_BW`)."""
    bw = peak_n / (mass_kg * G)
    rng = PEAK_FY_BW if component == "fy" else PEAK_FX_BW
    return _judge(rng, bw, field, f"{field} peaks at {peak_n:.4g} N", f" = {bw:.3g} body weights "
                  f"for {mass_kg:g} kg")


def check_grf_curve(curve: dict[str, Any], mass_kg: float, field: str) -> list[Finding]:
    """A subject's GRF curve of one stance (``t``, ``fx``/``fy``, ``unit`` "N" or "BW").

    Errors: a vertical force that is never positive (the ground only pushes: a sign flip, or
    the force on the plate instead of on the body), peaks no walking stance has
    (:data:`PEAK_FY_BW`, :data:`PEAK_FX_BW`), with the unit named when the numbers fit the
    other unit (a curve labelled BW whose values are newtons, or the reverse)."""
    out: list[Finding] = []
    unit = curve.get("unit")
    bw_n = mass_kg * G
    for comp in ("fy", "fx"):
        vals = curve.get(comp)
        if vals is None or len(vals) == 0:
            continue
        v = np.asarray(vals, dtype=float)
        where = f"{field}.{comp}"
        to_bw = 1.0 if unit == "BW" else 1.0 / bw_n
        peak = float(np.max(v) if comp == "fy" else np.max(np.abs(v))) + 0.0  # no "-0"
        peak_bw = peak * to_bw
        if comp == "fy" and peak <= 0:
            out.append(Finding("grf_sign", "error", where,
                               f"{where}: the vertical force is never positive (max {peak:.4g} "
                               f"{unit}); the ground only pushes: is the sign flipped (the force "
                               f"on the plate, not on the body)?"))
            continue
        rng = PEAK_FY_BW if comp == "fy" else PEAK_FX_BW
        level = rng.level(peak_bw)
        if level is None:
            continue
        other = None
        if unit == "BW" and rng.level(peak / bw_n) is None:
            other = (f"the values look like newtons ({peak:.4g} N = {peak / bw_n:.3g} BW for "
                     f"{mass_kg:g} kg): give unit \"N\"")
        elif unit == "N" and rng.level(peak) is None:
            other = f"the values look like body weights ({peak:.4g}): give unit \"BW\""
        if other:
            size = "" if unit == "BW" else f" = {peak_bw:.3g} body weights for {mass_kg:g} kg"
            out.append(Finding("grf_unit", "error", where,
                               f"{where} is labelled {unit!r} but peaks at {peak:.4g} {unit}"
                               f"{size}; {other}"))
        else:
            out += _judge(rng, peak_bw, where, f"{where} peaks at {peak:.4g} {unit}",
                          f" = {peak_bw:.3g} body weights for {mass_kg:g} kg")
    return out


def check_belt_speed(belt_speed_mps: float, field: str = "belt_speed") -> list[Finding]:
    """A treadmill belt speed (m/s) against :data:`BELT_SPEED_MPS`."""
    if not math.isfinite(belt_speed_mps):
        return [Finding("belt_speed_range", "error", field,
                        f"{field} = {belt_speed_mps!r} must be a finite number of m/s")]
    if belt_speed_mps < 0:
        return [Finding("belt_speed_sign", "error", field,
                        f"{field} = {belt_speed_mps:g} m/s: give the belt's speed as a positive "
                        f"number (it runs backwards under a walker facing forwards; see "
                        f"slipfit.models.plausibility.BELT_SPEED_MPS)")]
    return _judge(BELT_SPEED_MPS, belt_speed_mps, field, f"{field} = {belt_speed_mps:g} m/s")


def check_cop_travel(cop_displacement_m: dict[str, float], step_length_m: dict[str, float],
                     leg_length_m: float, belt_speed_mps: float | None,
                     field: str = "targets.cop_displacement") -> list[Finding]:
    """A recording's mean COP travel per stance and its step lengths (m), per leg.

    COP travel backwards beyond :data:`COP_TRAVEL_M` under a foot, or steps shorter than 0.1 l0,
    without a belt speed: an error (a treadmill recording read as overground: give the belt
    speed).  With a belt speed, backwards travel is a warning (the belt speed may be too low)."""
    back = {leg: v for leg, v in cop_displacement_m.items()
            if v is not None and COP_TRAVEL_M.level(v) is not None}
    back_err = {leg: v for leg, v in back.items() if COP_TRAVEL_M.level(v) == "error"}
    short = {leg: v for leg, v in step_length_m.items() if v is not None and v < 0.1 * leg_length_m}
    text_c = ", ".join(f"{leg} {v:+.3g} m" for leg, v in back.items())
    text_s = ", ".join(f"{leg} {v:+.3g} m" for leg, v in short.items())
    if not belt_speed_mps:
        if back_err or short:
            what = []
            if back_err:
                what.append(f"the COP travels backwards under the feet ({text_c} per stance)")
            if short:
                what.append(f"the steps are shorter than 0.1 leg lengths (step_length {text_s})")
            return [Finding("treadmill_without_belt_speed", "error",
                            field if back_err else "targets.step_length",
                            " and ".join(what) + ": a treadmill recording read without its belt "
                            "speed? give the belt speed (slipfit ingest --belt-speed M/S)")]
        if back:
            return [Finding("cop_backwards", "warning", field,
                            f"the COP travels backwards under the foot ({text_c} per stance)")]
        return []
    out = []
    if back:
        out.append(Finding("cop_backwards", "warning", field,
                           f"with the belt speed {belt_speed_mps:g} m/s the COP still travels "
                           f"backwards under the foot ({text_c} per stance): is the belt speed "
                           f"right?"))
    if short:
        out.append(Finding("short_steps", "error", "targets.step_length",
                            f"step_length {text_s}: shorter than 0.1 leg lengths with the belt "
                            f"speed {belt_speed_mps:g} m/s: is the belt speed right?"))
    return out


def check_recording(subject: dict[str, Any], belt_speed_mps: float | None) -> list[Finding]:
    """An ingested recording (a subject dict of :func:`slipfit.fits.ingest.pipeline.ingest`):
    the belt speed, the COP travel and steps of a treadmill recording read without its belt
    speed (:func:`check_cop_travel`), then the scale, walking speed and steps."""
    out = check_belt_speed(belt_speed_mps) if belt_speed_mps is not None else []
    tg = subject.get("targets") or {}
    l0 = float(subject["leg_length_m"])
    out += check_cop_travel(tg.get("cop_displacement") or {}, tg.get("step_length") or {}, l0,
                            belt_speed_mps)
    if any(f.level == "error" for f in out):
        return out
    out += check_scale(float(subject["mass_kg"]), l0)
    speed = subject.get("speed_mps")
    if isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0:
        out += check_walking_speed(float(speed), l0)
    for leg, v in (tg.get("step_length") or {}).items():
        if isinstance(v, (int, float)) and math.isfinite(v):
            out += check_step_length(float(v), l0, f"targets.step_length.{leg}")
    lift_off = ((subject.get("provenance") or {}).get("leg_length") or {}).get("lift_off_per_leg_m")
    out += check_lift_off_leg(dict(lift_off or {}), l0)
    return out


def check_subject_targets(targets: dict[str, Any], *, mass_kg: float, leg_length_m: float,
                          speed_mps: float | None, legs: Sequence[str]) -> list[Finding]:
    """The SI targets of a subject (SPEC section 9) against the ranges of walking: the walking
    speed (Froude, and against the targets' own stride length / stride time), step lengths,
    times on one foot and steps at the walking speed, the peak vertical force; and times that
    contradict each other (a phase longer than its stance)."""
    out: list[Finding] = []

    def per_leg(name: str) -> dict[str, float]:
        v = targets.get(name)
        return dict(v) if isinstance(v, dict) else {}

    speed = speed_mps
    speed_field = "speed_mps"
    if speed is None and isinstance(targets.get("speed"), (int, float)):
        speed, speed_field = float(targets["speed"]), "targets.speed"
    if speed is None and isinstance(targets.get("stride_length"), (int, float)) \
            and isinstance(targets.get("stride_time"), (int, float)) and targets["stride_time"] > 0:
        speed, speed_field = targets["stride_length"] / targets["stride_time"], \
            "targets.stride_length / targets.stride_time"
    if speed is not None:
        out += check_walking_speed(speed, leg_length_m, speed_field)
        if speed > 0:
            out += check_stride_speed(targets, speed, legs, speed_field)
    if isinstance(targets.get("speed"), (int, float)) and speed_field != "targets.speed":
        out += check_walking_speed(float(targets["speed"]), leg_length_m, "targets.speed")
    for leg, v in per_leg("step_length").items():
        out += check_step_length(v, leg_length_m, f"targets.step_length.{leg}")
    if isinstance(targets.get("stride_length"), (int, float)):
        out += check_step_length(targets["stride_length"] / 2, leg_length_m, "targets.stride_length / 2")
    if speed is not None and speed > 0:
        for name in ("stance_time", "single_support", "step_time"):
            for leg, v in per_leg(name).items():
                out += check_stance_travel(v, speed, leg_length_m, f"targets.{name}.{leg}")
        if isinstance(targets.get("stride_time"), (int, float)):
            out += check_stance_travel(targets["stride_time"] / 2, speed, leg_length_m,
                                       "targets.stride_time / 2")
    for leg, v in per_leg("peak_fy").items():
        out += check_peak_force(v, mass_kg, f"targets.peak_fy.{leg}")
    stance = per_leg("stance_time")
    for name in ("single_support", "double_support"):
        for leg, v in per_leg(name).items():
            for other, st in stance.items():
                if name == "single_support" and other != leg:
                    continue
                if v >= st:
                    out.append(Finding("phase_longer_than_stance", "error", f"targets.{name}.{leg}",
                                       f"targets.{name}.{leg} = {v:g} s is not shorter than "
                                       f"targets.stance_time.{other} = {st:g} s (a phase of a "
                                       f"stance is part of it)"))
    return out


# ------------------------------------------------------------------------- fitted gaits
#: Ranges a fitted gait is judged by (:mod:`slipfit.fits.fitting.quality`); non-dimensional.
OWN_STANCE_FY_BW = Range(
    "own_stance_fy", "BW", None, 0.3, None, None,
    "in its own single support a walking leg carries the body: the vertical force dips to "
    "0.6-0.8 BW at mid-stance (Winter 2009), never near 0; below 0.3 BW the leg is unloaded in "
    "the stance it is meant to carry.  A fit holds >= 0.5 BW: the mid-stance valley stays above "
    "~0.6 BW up to fast walking and is shallower when slow; below 0.5 BW the COM is in near free "
    "fall, ay < -g/2, in the one phase where a single leg must carry it",
    fit_below=0.5)
COP_TRAVEL_L0 = Range(
    "cop_travel", "l0", None, 0.0, FOOT_LENGTH, None,
    "the COP moves forwards from heel to toe (Perry & Burnfield 2010) and stays under the foot: "
    "0 <= p(LO) - p(TD) <= a foot length (FOOT_LENGTH); a fit holds the same",
    fit_below=0.0, fit_above=FOOT_LENGTH)
#: The touchdown angle's plausible range of the angle touchdown law's record (laws.py).
_TD_FIT = TOUCHDOWN_LAWS["angle"].plausible["td_angle"]
TD_ANGLE_RAD = Range(
    "td_angle", "rad", None, math.radians(1.0), math.radians(25.0), None,
    "the thesis bounds the touchdown angle to 1-20 deg from the vertical (SPEC section 5; a fit's "
    "bounds, those of the angle touchdown law's record) and Table 4.2 measures 0.04-0.30 rad "
    "(2-17 deg) in stroke survivors; Geyer et al. 2006's walking gait lands at 21 deg (SPEC "
    "section 8): outside 1-25 deg no walker lands",
    fit_below=_TD_FIT[0], fit_above=_TD_FIT[1])
COM_EXCURSION_L0 = Range(
    "com_excursion", "l0", None, None, 0.15, None,
    "the COM rises and falls 4-5 cm in a walking stride (Perry & Burnfield 2010), about "
    "0.05 l0; above 0.15 l0 the model bounces as no walker does")
COM_EXCURSION_M = Range(
    "com_excursion_m", "m", None, None, None, None,
    "2.7 cm at 0.7 m/s to 4.8 cm at 1.6 m/s (Orendurff et al. 2004, J Rehabil Res Dev 41(6A) "
    "829-834); a fit holds <= 8 cm, which leaves room for stiff-legged and pathological gait and "
    "rejects the 10-40 cm bounces of unloaded single supports (the warning is COM_EXCURSION_L0)",
    fit_above=0.08)


def _legs_text(values, fmt: str = ".3g", unit: str = "") -> str:
    return ", ".join(f"{leg} {v:{fmt}}{unit}" for leg, v in values.items())


def check_gait_outputs(outputs) -> list[Finding]:
    """Warnings of a fitted (or solved) gait's SPEC section 6 outputs (non-dimensional) against
    the walking ranges above: COP travel (:data:`COP_TRAVEL_L0`, codes ``cop_backwards``,
    ``cop_off_foot``), touchdown angles (:data:`TD_ANGLE_RAD`, ``td_angle_range``) and the COM's
    vertical excursion (:data:`COM_EXCURSION_L0`, ``com_bounce``).  Fields are output names."""
    out: list[Finding] = []
    cop = outputs.get("cop_displacement") or {}
    back = {leg: v for leg, v in cop.items() if COP_TRAVEL_L0.warn_below is not None
            and v < COP_TRAVEL_L0.warn_below - 1e-3}
    if back:
        out.append(Finding("cop_backwards", "warning", "cop_displacement",
                           f"the COP travels backwards under the foot: p(LO) - p(TD) "
                           f"{_legs_text(back)} l0 (see COP_TRAVEL_L0)"))
    off = {leg: abs(v) for leg, v in cop.items() if abs(v) > COP_TRAVEL_L0.warn_above}
    if off:
        out.append(Finding("cop_off_foot", "warning", "cop_displacement",
                           f"the COP moves {_legs_text(off)} l0 under the foot (|p(LO) - p(TD)|), "
                           f"more than a foot length ({FOOT_LENGTH:g} l0)"))
    td = outputs.get("theta_td") or {}
    odd = {leg: math.degrees(v) for leg, v in td.items() if TD_ANGLE_RAD.level(v)}
    if odd:
        out.append(Finding("td_angle_range", "warning", "theta_td",
                           f"touchdown angles {_legs_text(odd, '.1f', ' deg')} outside "
                           f"{math.degrees(TD_ANGLE_RAD.warn_below):.0f}-"
                           f"{math.degrees(TD_ANGLE_RAD.warn_above):.0f} deg"))
    ce = outputs.get("com_excursion")
    if ce is not None and COM_EXCURSION_L0.level(ce):
        out.append(Finding("com_bounce", "warning", "com_excursion",
                           f"COM vertical excursion {ce:.3g} l0, above "
                           f"{COM_EXCURSION_L0.warn_above:g} l0 (walkers: ~0.05 l0)"))
    return out
