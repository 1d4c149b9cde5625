"""Outputs of a periodic gait (SPEC section 6): names, unit kinds, and their computation."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import minimize_scalar

from .units import Scale

if TYPE_CHECKING:  # pragma: no cover
    from .simulate import Gait, Phase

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


def _first(events: list[dict], leg: str, kind: str, after: float = -math.inf) -> dict:
    for e in events:
        if e["leg"] == leg and e["kind"] == kind and e["t"] > after:
            return e
    raise RuntimeError(f"no {kind} event of leg {leg!r} after t = {after:.6g} in the stride")


def _refined_extreme(phases: list["Phase"], leg: str | None, what: str, t0: float, t1: float,
                     sign: float) -> float:
    """max (sign = 1) or min (sign = -1) of ``what`` ("fy" of ``leg`` or "y") over [t0, t1].

    The best sample is refined on the phase's dense output with a bounded scalar search between
    its neighbours (the samples are the solver steps plus a uniform grid).
    """
    best, arg = -math.inf, None
    for ph in phases:
        if leg is not None and leg not in ph.legs:
            continue
        m = np.flatnonzero((ph.t >= t0 - 1e-12) & (ph.t <= t1 + 1e-12))
        if not m.size:
            continue
        vals = sign * (ph.fy[leg] if what == "fy" else ph.com[1])
        k = m[np.argmax(vals[m])]
        if vals[k] > best:
            best, arg = float(vals[k]), (ph, k, m)
    if arg is None:
        raise RuntimeError(f"no samples of {what} {leg or ''} in [{t0:.6g}, {t1:.6g}]")
    ph, k, m = arg
    lo, hi = ph.t[max(k - 1, m[0])], ph.t[min(k + 1, m[-1])]
    if hi > lo:
        k_leg = ph.legs.index(leg) if leg is not None else 0

        def f(t: float) -> float:
            a = ph.at(t)
            return -sign * (a["grf"][2 * k_leg + 1] if what == "fy" else a["xd"][1])

        r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
        best = max(best, -float(r.fun))
    return sign * best


def stride_outputs(gait: "Gait") -> dict[str, Any]:
    """SPEC section 6 outputs of the first stride of a simulated gait (non-dimensional).

    With i the start apex's leg and j the other, the stride [0, T] (T = time of the apex two
    steps later) holds TD_j, LO_i, TD_i, LO_j.  Stances and steps that straddle t = 0 are
    wrapped with the stride (exact for a periodic gait): stance_time[i] = t_LO,i + T - t_TD,i,
    step_time[j] = t_TD,j + T - t_TD,i, single_support[i] = t_TD,j + T - t_LO,j; lengths use the
    start stance's own touchdown COP p_i(TD) = p - cop_progress of the start apex.
    Percentages are of the stride time (%); step_frequency is 1 / step_time.
    """
    ap = gait.apex_events()
    T = ap[2]["t"]
    ev = [e for e in gait.events if e["t"] <= T + 1e-12]
    a0 = gait.apexes[0]
    i = a0.leg
    j = gait.config.other(i)
    td_j = _first(ev, j, "TD")
    lo_i = _first(ev, i, "LO", td_j["t"])
    td_i = _first(ev, i, "TD", lo_i["t"])
    lo_j = _first(ev, j, "LO", td_i["t"])
    p_td_i0 = ap[0]["p"] - a0.cop_progress
    out: dict[str, Any] = {}
    out["stance_time"] = {j: lo_j["t"] - td_j["t"], i: lo_i["t"] + T - td_i["t"]}
    out["single_support"] = {i: td_j["t"] + T - lo_j["t"], j: td_i["t"] - lo_i["t"]}
    out["double_support"] = {j: lo_i["t"] - td_j["t"], i: lo_j["t"] - td_i["t"]}
    out["step_time"] = {j: td_j["t"] + T - td_i["t"], i: td_i["t"] - td_j["t"]}
    out["step_length"] = {j: td_j["p"] - p_td_i0, i: td_i["p"] - td_j["p"]}
    out["stride_time"] = T
    out["stride_length"] = td_i["p"] - p_td_i0
    out["speed"] = out["stride_length"] / T
    out["step_frequency"] = {k: 1.0 / v for k, v in out["step_time"].items()}
    out["single_support_pct"] = {k: 100.0 * v / T for k, v in out["single_support"].items()}
    out["double_support_pct"] = {k: 100.0 * v / T for k, v in out["double_support"].items()}
    out["cop_displacement"] = {j: lo_j["p"] - td_j["p"], i: lo_i["p"] - p_td_i0}
    out["peak_fy"] = {leg: _refined_extreme(gait.phases, leg, "fy", 0.0, T, 1.0) for leg in (i, j)}
    out["theta_td"] = {j: -td_j["theta"], i: -td_i["theta"]}
    out["theta_lo"] = {i: lo_i["theta"], j: lo_j["theta"]}
    out["apex_speed"] = a0.vx
    y_max = _refined_extreme(gait.phases, None, "y", 0.0, T, 1.0)
    y_min = _refined_extreme(gait.phases, None, "y", 0.0, T, -1.0)
    out["com_excursion"] = y_max - y_min
    out["energy"] = float(gait.phases[0].energy[0])
    legs = gait.config.legs
    ordered = {}
    for name, (kind, per_leg) in OUTPUT_KINDS.items():
        v = out[name]
        ordered[name] = {leg: float(v[leg]) for leg in legs} if per_leg else float(v)
    return ordered


def outputs_to_si(outputs: dict[str, Any], scale: Scale) -> dict[str, Any]:
    """Convert :func:`stride_outputs` to SI with :class:`Scale` (+ ``cadence`` in steps/min).

    Percentages (kind ``dimensionless``) and angles (rad) are unchanged.
    """
    si: dict[str, Any] = {}
    for name, value in outputs.items():
        kind = OUTPUT_KINDS[name][0] if name in OUTPUT_KINDS else "dimensionless"
        si[name] = scale.to_si(value, kind)
    st = si["step_time"]
    si["cadence"] = {leg: 60.0 / v for leg, v in st.items()}
    return si


#: SI unit of every output (for summaries); percentages in %.
def output_unit(name: str, si: bool) -> str:
    """Unit string of output ``name`` (non-dimensional unit names when ``si`` is False)."""
    from .units import SI_UNITS

    if name in SI_ONLY_OUTPUTS:
        return SI_ONLY_OUTPUTS[name]
    if name.endswith("_pct"):
        return "%"
    kind = OUTPUT_KINDS[name][0]
    if si:
        return SI_UNITS[kind]
    nd = {"time": "sqrt(l0/g)", "length": "l0", "speed": "sqrt(g l0)", "force": "m g",
          "frequency": "sqrt(g/l0)", "energy": "m g l0", "angle": "rad", "dimensionless": "1"}
    return nd.get(kind, kind)
