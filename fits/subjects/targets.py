"""The target tables of a subject: names, SI units, value ranges, curve units and axes.

:data:`TARGET_KINDS` maps every fit target (the gait outputs of
:data:`slipfit.models.outputs.OUTPUT_KINDS` plus ``cadence``) to its unit kind and whether it is
per leg; :data:`TARGET_SI_UNITS` gives the SI unit a subject states it in; the ``*_TARGETS`` sets
say which values are positive, percentages or non-negative (checked by
:class:`slipfit.fits.subjects.subject.Subject`).
"""
from __future__ import annotations

from slipfit.models.outputs import OUTPUT_KINDS, SI_ONLY_OUTPUTS

#: Target name -> (unit kind, per leg?).  ``cadence`` has no model unit kind (SI only).
TARGET_KINDS: dict[str, tuple[str, bool]] = {**OUTPUT_KINDS, "cadence": ("cadence", True)}

#: SI unit of each target, as the subject gives it.
TARGET_SI_UNITS: dict[str, str] = {
    name: ("steps/min" if name == "cadence" else
           "%" if kind in ("dimensionless", "percent") else
           {"time": "s", "length": "m", "speed": "m/s", "force": "N", "angle": "rad",
            "frequency": "1/s", "energy": "J"}[kind])
    for name, (kind, _) in TARGET_KINDS.items()
}

#: Targets that must be > 0, percentages in (0, 100], and targets that must be >= 0.
POSITIVE_TARGETS = {"stance_time", "single_support", "double_support", "step_time", "step_length",
                    "step_frequency", "stride_time", "stride_length", "speed", "apex_speed", "peak_fy",
                    "theta_td", "cadence"}
PERCENT_TARGETS = {"single_support_pct", "double_support_pct"}
NONNEGATIVE_TARGETS = {"com_excursion"}

#: Units of a subject's GRF and power curves, their time axes, and the value fields of each.
GRF_UNITS = ("N", "BW")
POWER_UNITS = ("W", "W/kg", "BW*sqrt(g*l0)")
CURVE_AXES = ("time", "gait_cycle_pct")
CURVE_FIELDS = {"grf": ("fx", "fy"), "power": ("p", "p_vertical")}

assert set(SI_ONLY_OUTPUTS) <= set(TARGET_KINDS)
