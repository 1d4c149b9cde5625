"""Outputs of a periodic gait (SPEC section 6): one record per output, read by every layer.

Each :class:`OutputSpec` says how its value is keyed (:class:`Keying`: per gait, per leg, or per
step keyed by the step's LEADING leg), its unit kind (the SI unit follows from
:mod:`slipfit.models.units`, never from a second table), and how it is computed:

- ``formula(ev)``: the SPEC section 6 formula on the events of one stride
  (:class:`StrideEvents`).  The same formula runs on the numbers of a simulated event list
  (:func:`stride_outputs`) and on the CasADi symbols of the NLP's events
  (``GaitSymbols.spatiotemporal`` in :mod:`slipfit.ocp.transcription`): the NLP expresses such
  an output exactly (``nlp = NLP_EXACT``).
- outputs of the trajectory between events (peak vertical force, COM excursion) have a numeric
  version on the simulated gait's dense output (``from_trajectory``) and a symbolic version on
  the NLP's mesh nodes and collocation points (``from_nodes``, a smooth maximum: ``nlp =
  NLP_SAMPLED`` with the accuracy ``nlp_tolerance`` stated in the record: measured on the
  conformance gaits and built-in cases up to 3.1e-3 body weights for peak_fy, 4.8e-4 l0 for
  com_excursion, on the solver's own meshes of 8-12 intervals per phase).
- ``cadence`` exists in SI only (steps/min, the step frequency of the leading leg's step).

Per-leg outputs are ``{leg: value}``; per-gait outputs a plain number.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Callable, Protocol, Sequence

import casadi as ca
import numpy as np

from .units import ND_UNITS, SI_UNITS, Scale


class Keying(StrEnum):
    """How an output is keyed (SPEC section 6)."""

    GAIT = "gait"                # one number per gait
    LEG = "leg"                  # per leg: the leg whose stance (or swing) it describes
    LEADING_LEG = "leading leg"  # per step: keyed by the LEADING leg j of the step i -> j


NLP_EXACT = "exact"
"""The NLP's value is the formula on its event times and positions (equal to the re-simulated
value to the verification tolerance)."""
NLP_SAMPLED = "sampled"
"""The NLP's value is a smooth extremum over its mesh nodes and collocation points (equal to the
re-simulated value within the record's ``nlp_tolerance``)."""


@dataclass(frozen=True)
class StrideEvents:
    """The events of one stride (two steps from the first apex, t = 0 there), as numbers
    (a simulation) or CasADi symbols (the NLP).

    ``i`` is the stance leg at the first apex, ``j`` the other.  In time order: TD of j, LO of i,
    TD of i, LO of j, the apex two steps later at ``T`` (the stride time).  ``p_*`` are COP
    positions at those events (``p_td_i0``: the touchdown COP of i's stance at the first apex),
    ``theta_td_*`` touchdown angles (positive), ``theta_lo_*`` leg angles at lift-off.
    """

    i: str
    j: str
    T: Any
    t_td_j: Any
    t_lo_i: Any
    t_td_i: Any
    t_lo_j: Any
    p_td_i0: Any
    p_td_j: Any
    p_lo_i: Any
    p_td_i: Any
    p_lo_j: Any
    theta_td_j: Any
    theta_td_i: Any
    theta_lo_i: Any
    theta_lo_j: Any
    apex_speed: Any
    energy: Any

    @property
    def step_time(self) -> dict[str, Any]:
        """Keyed by the leading leg: t_TD,j - t_TD,i (the step i -> j wraps over the stride)."""
        return {self.j: self.t_td_j + self.T - self.t_td_i, self.i: self.t_td_i - self.t_td_j}

    @property
    def step_length(self) -> dict[str, Any]:
        """Keyed by the leading leg: p_j(TD) - p_i(TD), heel to heel."""
        return {self.j: self.p_td_j - self.p_td_i0, self.i: self.p_td_i - self.p_td_j}

    @property
    def single_support(self) -> dict[str, Any]:
        """Per leg: the time it is the only leg on the ground (t_TD,other - t_LO,other)."""
        return {self.i: self.t_td_j + self.T - self.t_lo_j, self.j: self.t_td_i - self.t_lo_i}

    @property
    def double_support(self) -> dict[str, Any]:
        """Keyed by the leading leg j: t_LO,i - t_TD,j."""
        return {self.j: self.t_lo_i - self.t_td_j, self.i: self.t_lo_j - self.t_td_i}

    @property
    def stride_length(self):
        return self.p_td_i - self.p_td_i0


class TrajectorySamples(Protocol):
    """What ``from_nodes`` reads of the NLP (implemented by ``GaitSymbols``): symbolic samples
    over one stride at every mesh node and collocation point."""

    def stance_fy(self, leg: str) -> list: ...   # vertical GRF of ``leg`` over its stance

    def com_heights(self) -> list: ...           # y over the stride


#: Sharpness of the smooth extrema of sampled outputs (per unit of the sampled quantity): the
#: log-sum-exp exceeds the sample maximum by at most ln(n) / SMOOTH_MAX_SHARPNESS.
SMOOTH_MAX_SHARPNESS = 1.0e4


def smooth_max(values: list, sharpness: float = SMOOTH_MAX_SHARPNESS):
    """Log-sum-exp maximum of CasADi samples, shifted by their maximum (smooth, never below the
    largest sample, at most ln(n)/sharpness above it)."""
    v = ca.vertcat(*values)
    m = ca.mmax(v)
    return m + ca.log(ca.sum1(ca.exp(sharpness * (v - m)))) / sharpness


def smooth_min(values: list, sharpness: float = SMOOTH_MAX_SHARPNESS):
    """Log-sum-exp minimum (see :func:`smooth_max`)."""
    return -smooth_max([-v for v in values], sharpness)


@dataclass(frozen=True)
class OutputSpec:
    """Record of one SPEC section 6 output (see the module docstring).

    Parameters
    ----------
    name, description : str
    keying : Keying
    unit_kind : str
        Kind of :data:`slipfit.models.units.SI_UNITS`; the value is non-dimensional.
    formula : callable(StrideEvents) -> value, optional
        Exact formula on the stride's events (numbers or symbols).
    from_trajectory : callable(gait, StrideEvents) -> value, optional
        Numeric value from a simulated gait's dense output (outputs between events).
    from_nodes : callable(TrajectorySamples, StrideEvents) -> value, optional
        Symbolic value at the NLP's nodes (outputs between events).
    nlp : {NLP_EXACT, NLP_SAMPLED} or None
        How the NLP expresses it (None: not at all).
    nlp_tolerance : float
        NLP_SAMPLED: how far the NLP value may lie from the re-simulated one (unit of the output).
    target : bool
        Whether a subject may give it as a fit target.
    fitted : bool
        Whether a fit's objective uses the target when a subject gives it (the NLP must express
        it).  peak_fy, com_excursion, theta_lo and energy are expressible but reported, not
        fitted, until their weights are settled (issue 12).
    sign : {"positive", "nonnegative", "percent", "any"}
        Admissible target values ("percent": in (0, 100]).
    si_only : bool
        Reported in SI only (cadence).
    thesis_target : int
        Column (1, 2, 3) of the output among the thesis' six spatio-temporal targets of the stroke
        fits (sec. 4.3.1, Tables 4.3-4.6: step length, single support, double support per leg);
        0 for the others.
    """

    name: str
    description: str
    keying: Keying
    unit_kind: str
    formula: Callable[[StrideEvents], Any] | None = None
    from_trajectory: Callable[[Any, StrideEvents], Any] | None = None
    from_nodes: Callable[[TrajectorySamples, StrideEvents], Any] | None = None
    nlp: str | None = NLP_EXACT
    nlp_tolerance: float = 0.0
    target: bool = True
    fitted: bool = True
    sign: str = "positive"
    si_only: bool = False
    thesis_target: int = 0

    @property
    def per_leg(self) -> bool:
        return self.keying != Keying.GAIT

    @property
    def si_unit(self) -> str:
        return SI_UNITS[self.unit_kind]

    @property
    def nd_unit(self) -> str:
        return ND_UNITS[self.unit_kind]

    def numeric(self, gait, ev: StrideEvents):
        """Value on a simulated gait (``ev`` its numeric :class:`StrideEvents`)."""
        return self.formula(ev) if self.formula is not None else self.from_trajectory(gait, ev)

    def symbolic(self, samples: TrajectorySamples, ev: StrideEvents):
        """Value in the NLP (``ev`` its symbolic :class:`StrideEvents`); None if not expressible."""
        if self.nlp is None:
            return None
        return self.formula(ev) if self.formula is not None else self.from_nodes(samples, ev)


# ---------------------------------------------------------------------------------------------
# Values between events (numeric: dense output of the simulation; symbolic: NLP nodes)
# ---------------------------------------------------------------------------------------------

#: Dense points between the best sample's neighbours when an extreme is refined.
N_REFINE = 63  # 64 points: dense_many evaluates in blocks of 64 columns


def _refined_extreme(phases: list, leg: str | None, what: str, t0: float, t1: float,
                     sign: float) -> float:
    """max (sign = 1) or min (sign = -1) of ``what`` ("fy" of ``leg`` or "y") over [t0, t1].

    The best sample is refined on the phase's dense output between its neighbours (the samples
    are the solver steps plus a uniform grid): :data:`N_REFINE` + 1 points there in one dense
    call, then the vertex of the parabola through the best of them and its two neighbours (its
    error ~ |f'''| delta^3 at their spacing delta, 2/63 of a sample spacing).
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
        a = ph.at_many(np.linspace(lo, hi, N_REFINE + 1))  # one dense call (rk)
        v = sign * (a["grf"][2 * k_leg + 1] if what == "fy" else a["xd"][1])
        i = int(np.argmax(v))
        peak = float(v[i])
        if 0 < i < N_REFINE:  # the vertex of the parabola through the best point and its neighbours
            curv = v[i - 1] - 2 * v[i] + v[i + 1]
            if curv < 0:
                peak -= 0.125 * (v[i + 1] - v[i - 1]) ** 2 / curv
        best = max(best, peak)
    return sign * best


def _peak_fy_numeric(gait, ev: StrideEvents) -> dict[str, float]:
    return {leg: _refined_extreme(gait.phases, leg, "fy", 0.0, ev.T, 1.0) for leg in (ev.i, ev.j)}


def _peak_fy_nodes(samples: TrajectorySamples, ev: StrideEvents) -> dict[str, Any]:
    return {leg: smooth_max(samples.stance_fy(leg)) for leg in (ev.i, ev.j)}


def _excursion_numeric(gait, ev: StrideEvents) -> float:
    y_max = _refined_extreme(gait.phases, None, "y", 0.0, ev.T, 1.0)
    y_min = _refined_extreme(gait.phases, None, "y", 0.0, ev.T, -1.0)
    return y_max - y_min


def _excursion_nodes(samples: TrajectorySamples, ev: StrideEvents):
    y = samples.com_heights()
    return smooth_max(y) - smooth_min(y)


# ---------------------------------------------------------------------------------------------
# The registry
# ---------------------------------------------------------------------------------------------

#: Output records by name, in the order of a RESULT's ``outputs``.
OUTPUTS: dict[str, OutputSpec] = {}


def register_output(spec: OutputSpec, *, replace: bool = False) -> OutputSpec:
    """Add ``spec`` to :data:`OUTPUTS` (ValueError if its name is taken, unless ``replace``)."""
    if spec.name in OUTPUTS and not replace:
        raise ValueError(f"output {spec.name!r} is already registered")
    if spec.unit_kind not in SI_UNITS:
        raise ValueError(f"output {spec.name!r}: unknown unit kind {spec.unit_kind!r}")
    if spec.formula is None and (spec.from_trajectory is None
                                 or (spec.nlp is not None and spec.from_nodes is None)):
        raise ValueError(f"output {spec.name!r} needs a formula, or from_trajectory (and "
                         "from_nodes when the NLP expresses it)")
    OUTPUTS[spec.name] = spec
    return spec


def _pct(d: dict, T) -> dict:
    return {k: 100 * v / T for k, v in d.items()}


for _spec in (
    OutputSpec("stance_time", "t_LO,i - t_TD,i of each leg's stance", Keying.LEG, "time",
               lambda e: {e.j: e.t_lo_j - e.t_td_j, e.i: e.t_lo_i + e.T - e.t_td_i}),
    OutputSpec("single_support", "time the leg is the only leg on the ground", Keying.LEG, "time",
               lambda e: e.single_support, thesis_target=2),
    OutputSpec("double_support", "t_LO,i - t_TD,j, keyed by the leading leg j", Keying.LEADING_LEG,
               "time", lambda e: e.double_support, thesis_target=3),
    OutputSpec("step_time", "t_TD,j - t_TD,i, keyed by the leading leg j", Keying.LEADING_LEG, "time",
               lambda e: e.step_time),
    OutputSpec("step_length", "p_j(TD) - p_i(TD) (heel to heel), keyed by the leading leg j",
               Keying.LEADING_LEG, "length", lambda e: e.step_length, thesis_target=1),
    OutputSpec("step_frequency", "1 / step_time, keyed by the leading leg", Keying.LEADING_LEG,
               "frequency", lambda e: {k: 1 / v for k, v in e.step_time.items()}),
    OutputSpec("single_support_pct", "single support as a share of the stride time", Keying.LEG,
               "percent", lambda e: _pct(e.single_support, e.T), sign="percent"),
    OutputSpec("double_support_pct", "double support as a share of the stride time, keyed by the "
               "leading leg", Keying.LEADING_LEG, "percent", lambda e: _pct(e.double_support, e.T),
               sign="percent"),
    OutputSpec("cop_displacement", "p(LO) - p(TD) of each leg's stance", Keying.LEG, "length",
               lambda e: {e.j: e.p_lo_j - e.p_td_j, e.i: e.p_lo_i - e.p_td_i0}, sign="any"),
    OutputSpec("peak_fy", "largest vertical GRF of each leg over its stance", Keying.LEG, "force",
               from_trajectory=_peak_fy_numeric, from_nodes=_peak_fy_nodes, nlp=NLP_SAMPLED,
               nlp_tolerance=5e-3, fitted=False),
    OutputSpec("theta_td", "touchdown angle of each leg", Keying.LEG, "angle",
               lambda e: {e.j: e.theta_td_j, e.i: e.theta_td_i}),
    OutputSpec("theta_lo", "leg angle of each leg at lift-off", Keying.LEG, "angle",
               lambda e: {e.i: e.theta_lo_i, e.j: e.theta_lo_j}, sign="any", fitted=False),
    OutputSpec("stride_time", "time of two steps", Keying.GAIT, "time", lambda e: e.T),
    OutputSpec("stride_length", "distance of two steps (sum of the step lengths)", Keying.GAIT,
               "length", lambda e: e.stride_length),
    OutputSpec("speed", "walking speed = stride length / stride time (not the apex speed)",
               Keying.GAIT, "speed", lambda e: e.stride_length / e.T),
    OutputSpec("apex_speed", "COM speed at the first apex", Keying.GAIT, "speed",
               lambda e: e.apex_speed),
    OutputSpec("com_excursion", "vertical COM excursion max y - min y over the stride", Keying.GAIT,
               "length", from_trajectory=_excursion_numeric, from_nodes=_excursion_nodes,
               nlp=NLP_SAMPLED, nlp_tolerance=2e-3, sign="nonnegative", fitted=False),
    OutputSpec("energy", "energy E (eq. 3.1) at the first apex", Keying.GAIT, "energy",
               lambda e: e.energy, sign="any", fitted=False),
    OutputSpec("cadence", "steps per minute = 60 / step_time (s), keyed by the leading leg; SI only",
               Keying.LEADING_LEG, "cadence", lambda e: {k: 1 / v for k, v in e.step_time.items()},
               si_only=True),
):
    register_output(_spec)


def model_outputs() -> list[OutputSpec]:
    """The records of the non-dimensional outputs (all but the SI-only ones), in order."""
    return [s for s in OUTPUTS.values() if not s.si_only]


def nlp_outputs() -> list[OutputSpec]:
    """The records the NLP expresses (exactly or sampled), in order."""
    return [s for s in model_outputs() if s.nlp is not None]


def fitted_outputs() -> list[OutputSpec]:
    """The records a fit's objective uses when a subject gives them (NLP-expressible, fitted)."""
    return [s for s in nlp_outputs() if s.fitted]


def thesis_targets() -> list[OutputSpec]:
    """The thesis' six spatio-temporal targets of the stroke fits (three per-leg outputs)."""
    return sorted((s for s in OUTPUTS.values() if s.thesis_target), key=lambda s: s.thesis_target)


#: Output name -> (unit kind, per leg?) of the non-dimensional outputs (derived from
#: :data:`OUTPUTS`).  Per-leg outputs are ``{leg: value}``; double_support, step_time,
#: step_length, step_frequency and double_support_pct are keyed by the LEADING leg of the step.
OUTPUT_KINDS: dict[str, tuple[str, bool]] = {s.name: (s.unit_kind, s.per_leg) for s in model_outputs()}
#: Outputs that exist in SI only and their SI unit: cadence[j] = 60 / step_time[j] in steps/min.
SI_ONLY_OUTPUTS: dict[str, str] = {s.name: s.si_unit for s in OUTPUTS.values() if s.si_only}


# ---------------------------------------------------------------------------------------------
# Numeric evaluation on a simulated gait
# ---------------------------------------------------------------------------------------------

def _first(events: list[dict], leg: str, kind: str, after: float = -math.inf) -> dict:
    for e in events:
        if e["leg"] == leg and e["kind"] == kind and e["t"] > after:
            return e
    raise RuntimeError(f"no {kind} event of leg {leg!r} after t = {after:.6g} in the stride")


def stride_events(gait) -> StrideEvents:
    """The :class:`StrideEvents` of the first stride of a simulated gait (numbers).

    With i the start apex's leg and j the other, the stride [0, T] (T = time of the apex two
    steps later) holds TD_j, LO_i, TD_i, LO_j; the start stance's touchdown COP is
    p_i(TD) = p - cop_progress of the start apex.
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
    return StrideEvents(i, j, T, td_j["t"], lo_i["t"], td_i["t"], lo_j["t"],
                        ap[0]["p"] - a0.cop_progress, td_j["p"], lo_i["p"], td_i["p"], lo_j["p"],
                        -td_j["theta"], -td_i["theta"], lo_i["theta"], lo_j["theta"], a0.vx,
                        _start_energy(gait.phases[0]))


def _start_energy(phase) -> float:
    """Energy at the start of ``phase`` (its first recorded sample), without recording the
    phase's samples when they are computed lazily (one dense evaluation instead)."""
    if not phase.recorded:
        return float(phase.at(phase.span[0])["energy"][0])
    return float(phase.energy[0])


def stride_outputs(gait, names: Sequence[str] | None = None) -> dict[str, Any]:
    """SPEC section 6 outputs of the first stride of a simulated gait (non-dimensional).

    ``names``: only these outputs (None: all of :func:`model_outputs`); an output computed from
    the trajectory (e.g. ``peak_fy``) records the phases' samples, the event formulas (e.g.
    ``speed``) do not.  KeyError for a name that is not a non-dimensional output.

    Stances and steps that straddle t = 0 are wrapped with the stride (exact for a periodic
    gait): stance_time[i] = t_LO,i + T - t_TD,i, step_time[j] = t_TD,j + T - t_TD,i,
    single_support[i] = t_TD,j + T - t_LO,j.  Percentages are of the stride time (%);
    step_frequency is 1 / step_time.  Every value comes from its :data:`OUTPUTS` record.
    """
    ev = stride_events(gait)
    legs = gait.config.legs
    out = {}
    specs = model_outputs() if names is None else [_model_output(n) for n in names]
    for spec in specs:
        v = spec.numeric(gait, ev)
        out[spec.name] = {leg: float(v[leg]) for leg in legs} if spec.per_leg else float(v)
    return out


def _model_output(name: str) -> OutputSpec:
    spec = OUTPUTS.get(name)
    if spec is None or spec.si_only:
        raise KeyError(f"{name!r} is not a non-dimensional output {sorted(OUTPUT_KINDS)}")
    return spec


def outputs_to_si(outputs: dict[str, Any], scale: Scale) -> dict[str, Any]:
    """Convert :func:`stride_outputs` to SI with :class:`Scale` (+ ``cadence`` in steps/min
    when ``step_time`` is among ``outputs``).

    Percentages and angles are unchanged.
    """
    si: dict[str, Any] = {}
    for name, value in outputs.items():
        spec = OUTPUTS.get(name)
        si[name] = scale.to_si(value, spec.unit_kind if spec is not None else "dimensionless")
    st = si.get("step_time")
    if st is not None:  # absent when only some outputs were computed (stride_outputs' names)
        si["cadence"] = {leg: 60.0 / v for leg, v in st.items()}
    return si


def output_unit(name: str, si: bool) -> str:
    """Unit string of output ``name`` (the non-dimensional unit's name when ``si`` is False)."""
    spec = OUTPUTS[name]
    if spec.si_only:
        return spec.si_unit
    return spec.si_unit if si else spec.nd_unit
