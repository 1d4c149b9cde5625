"""Outputs of a periodic gait (SPEC section 6): names, unit kinds, and their computation."""
from __future__ import annotations

#: Output name -> (unit kind of :mod:`slipfit.models.units`, per-leg?).  Per-leg outputs are
#: ``{leg: value}``; double_support, step_time, step_length, step_frequency and
#: double_support_pct are keyed by the LEADING leg of the step.
OUTPUT_KINDS: dict[str, tuple[str, bool]] = {
    "stance_time": ("time", True),
    "single_support": ("time", True),
    "double_support": ("time", True),
    "step_time": ("time", True),
    "step_length": ("length", True),
    "step_frequency": ("frequency", True),
    "single_support_pct": ("dimensionless", True),
    "double_support_pct": ("dimensionless", True),
    "cop_displacement": ("length", True),
    "peak_fy": ("force", True),
    "theta_td": ("angle", True),
    "theta_lo": ("angle", True),
    "stride_time": ("time", False),
    "stride_length": ("length", False),
    "speed": ("speed", False),
    "apex_speed": ("speed", False),
    "com_excursion": ("length", False),
    "energy": ("energy", False),
}
#: Outputs that exist in SI only: cadence[j] = 60 / step_time[j] in steps/min.
SI_ONLY_OUTPUTS: dict[str, str] = {"cadence": "steps/min"}
