"""The target tables of a subject: names, SI units, value ranges, curve units and axes.

:data:`TARGET_KINDS` maps every fit target (the records of :data:`slipfit.models.outputs.OUTPUTS`
that may be targets, ``cadence`` included) to its unit kind and whether it is per leg; :data:`TARGET_SI_UNITS` gives the SI unit a subject states it in; the ``*_TARGETS`` sets
say which values are positive, percentages or non-negative (checked by
:class:`slipfit.fits.subjects.subject.Subject`).
"""
from __future__ import annotations

from slipfit.models.outputs import OUTPUTS, SI_ONLY_OUTPUTS

#: Target name -> (unit kind, per leg?): every output record that may be a target (the SI-only
#: ``cadence`` has its own kind, steps/min).
TARGET_KINDS: dict[str, tuple[str, bool]] = {s.name: (s.unit_kind, s.per_leg) for s in OUTPUTS.values()
                                             if s.target}

#: SI unit of each target, as the subject gives it (from the output records' unit kinds).
TARGET_SI_UNITS: dict[str, str] = {s.name: s.si_unit for s in OUTPUTS.values() if s.target}

#: Targets that must be > 0, percentages in (0, 100], and targets that must be >= 0 (the records'
#: ``sign``).
POSITIVE_TARGETS = {s.name for s in OUTPUTS.values() if s.target and s.sign == "positive"}
PERCENT_TARGETS = {s.name for s in OUTPUTS.values() if s.target and s.sign == "percent"}
NONNEGATIVE_TARGETS = {s.name for s in OUTPUTS.values() if s.target and s.sign == "nonnegative"}

#: Units of a subject's GRF and power curves, their time axes, and the value fields of each.
GRF_UNITS = ("N", "BW")
POWER_UNITS = ("W", "W/kg", "BW*sqrt(g*l0)")
CURVE_AXES = ("time", "gait_cycle_pct")
CURVE_FIELDS = {"grf": ("fx", "fy"), "power": ("p", "p_vertical")}

assert set(SI_ONLY_OUTPUTS) <= set(TARGET_KINDS)
