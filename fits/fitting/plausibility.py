"""Plausible gaits as constraints of a fit (issue 12), and their margins on the fitted gait.

A gait a biomechanist would reject is not a good fit, whatever its error.  The checks (each with a
physical bound the user can change through the fit option ``plausibility``) are evaluated on
every fitted gait and reported with their margins (``FitResult.plausibility``); they are
CONSTRAINTS of the fit NLP when the option asks for it (``plausibility=True`` or
``{"constrain": true, ...}``).  Not by default: with the constraints on, 5 of the 15 stroke
subjects solve (a leg loaded in its own single support at a measured touchdown angle theta needs
k~ > Fy_min / (1 - cos theta_other): k~ 100-1250 for Table 4.2's slow walkers' 0.04-0.14 rad, where
the continuation stalls), and the thesis' 20 deg touchdown bound
excludes the common 20-21 deg human touchdown of brisk walking.  The checks:

- **law parameter ranges** of the model's laws (:attr:`slipfit.models.laws.CopLaw.plausible`,
  :attr:`~slipfit.models.laws.TouchdownLaw.plausible`): the COP moves forward (mu >= 0 under
  omega2, d >= 0 under tan, u_td >= 0 under omega1), the touchdown angle within the thesis'
  1-20 deg (for a state-dependent touchdown law: the angles the gait lands with);
- **COP displacement** p(LO) - p(TD) of each stance within [0, foot length]
  (:data:`slipfit.models.laws.FOOT_LENGTH` l0 by default, or ``foot_length_m``);
- **loaded single support**: the vertical force of each leg at every node of its own single
  support >= ``fy_single_support_min`` body weights (default: the ``fit_below`` of
  :data:`slipfit.models.plausibility.OWN_STANCE_FY_BW`, 0.5 BW, with its reasons);
- **COM vertical excursion** max y - min y over the stride <= ``com_excursion_max_m`` (default:
  the ``fit_above`` of :data:`slipfit.models.plausibility.COM_EXCURSION_M`, 0.08 m);

Every default number is a ``fit_*`` limit of a :class:`slipfit.models.plausibility.Range`, the
record whose ``warn_*`` limits the quality warnings use: one record per quantity, two levels.
- optionally ``td_tolerance`` (rad): each touchdown angle within that of the measured one (the
  subject's ``theta_td`` target), and ``cop_nodes``: the COP law record's node-wise conditions
  (:attr:`~slipfit.models.laws.CopLaw.plausibility`: never behind the heel, within a foot, moving
  forward), off by default (implied by the ranges above for the built-in laws; with mu = 0 every
  node's condition is active at once, a degenerate set for IPOPT).

Every bound is an NLP parameter, so the target continuation of a fit (:mod:`.startgait`) starts
from bounds the template gait meets (:meth:`PlausibilityTerms.relaxed_values`) and tightens them
to the user's as it reaches the data: the template at 20 deg is continued to a measured 3 deg.
:meth:`PlausibilityTerms.margins` evaluates every check on the re-simulated gait (value, bound,
signed margin, inside or not) for the fit's result.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable, Mapping

import casadi as ca
import numpy as np

from slipfit.models.laws import FOOT_LENGTH, Stance
from slipfit.models.plausibility import COM_EXCURSION_M, COP_TRAVEL_L0, OWN_STANCE_FY_BW
from slipfit.models.params import ModelConfig, Params

#: How far a re-simulated value may lie outside its bound and still count as inside (the NLP
#: imposes the checks at its nodes: the re-simulation differs by the mesh's discretisation
#: error; a sampled extremum such as the COM excursion by its smooth-max accuracy).
MARGIN_TOLERANCE = 2e-3

#: How far inside its relaxed bound the template gait starts (relaxed_values).
RELAX_MARGIN = 0.02


@dataclass(frozen=True)
class PlausibilityOptions:
    """What a fit requires of a plausible gait (see the module docstring; ``None`` switches a
    check off).  Lengths in m or per leg length as named, forces in body weights, angles in rad."""

    enabled: bool = True
    constrain: bool = False
    param_ranges: bool = True
    cop_displacement: bool = True
    foot_length: float | None = None
    foot_length_m: float | None = None
    fy_single_support_min: float | None = OWN_STANCE_FY_BW.fit_below
    com_excursion_max_m: float | None = COM_EXCURSION_M.fit_above
    td_tolerance: float | None = None
    cop_nodes: bool = False

    @classmethod
    def from_option(cls, raw: Any) -> "PlausibilityOptions":
        """From the fit option ``plausibility``: None (the defaults: checks reported, not
        constrained), True (the default bounds as NLP constraints), False (no checks), or a dict
        of fields (ValueError naming a bad one)."""
        if raw is None:
            return cls()
        if raw is True:
            return cls(constrain=True)
        if raw is False:
            return cls(enabled=False)
        if isinstance(raw, PlausibilityOptions):
            return raw
        if not isinstance(raw, Mapping):
            raise ValueError(f"plausibility = {raw!r}: give true, false or a dict of "
                             f"{sorted(cls.__dataclass_fields__)}")
        bad = set(raw) - set(cls.__dataclass_fields__)
        if bad:
            raise ValueError(f"plausibility: unknown field(s) {sorted(bad)}; known: "
                             f"{sorted(cls.__dataclass_fields__)}")
        out = cls(**dict(raw))
        for name in ("foot_length", "foot_length_m", "com_excursion_max_m", "td_tolerance"):
            v = getattr(out, name)
            if v is not None and (not isinstance(v, (int, float)) or isinstance(v, bool)
                                  or not math.isfinite(v) or v <= 0):
                raise ValueError(f"plausibility.{name} = {v!r} must be a positive number or null")
        v = out.fy_single_support_min
        if v is not None and (not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v)):
            raise ValueError(f"plausibility.fy_single_support_min = {v!r} must be a number or null")
        for name in ("enabled", "constrain", "param_ranges", "cop_displacement", "cop_nodes"):
            if not isinstance(getattr(out, name), bool):
                raise ValueError(f"plausibility.{name} = {getattr(out, name)!r} must be true or false")
        return out

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Check:
    """One plausibility condition ``lower <= value <= upper`` (either bound may be None).

    ``symbolic(sym)`` gives the NLP expressions it holds for (a list: one per node or leg),
    ``numeric(gait, params)`` the value on a simulated gait (the extreme over the same samples).
    ``key`` names its bound parameters in the NLP and in ``hook_values``."""

    key: str
    label: str
    lower: float | None
    upper: float | None
    unit: str
    symbolic: Callable[[Any], list]
    numeric: Callable[[Any, Params], float]
    equality: bool = False


def _pkey(check_key: str, side: str) -> str:
    return f"plaus:{check_key}:{side}"


@dataclass
class PlausibilityTerms:
    """The checks of one fit (model, subject, options) as NLP constraints and numeric margins."""

    options: PlausibilityOptions
    checks: list[Check] = field(default_factory=list)

    @classmethod
    def build(cls, options: PlausibilityOptions, config: ModelConfig, legs, *,
              leg_length_m: float, free: set[tuple[str, str]] | None = None,
              measured_td: Mapping[str, float] | None = None,
              walking_speed: float | None = None) -> "PlausibilityTerms":
        """The checks for ``config`` (see the module docstring).  ``free``: the NLP's free
        (parameter, leg) pairs (a range constrains only free parameters; fixed ones are the
        user's choice and only reported); ``measured_td``: the subject's touchdown angles (rad)
        for ``td_tolerance``; ``walking_speed`` (non-dimensional): an equality of the NLP's
        walking speed (fit option ``walking_speed="equality"``), continued like the bounds."""
        terms = cls(options)
        legs = list(legs)
        sym_legs = legs[:1] if config.symmetric else legs
        free = set(free or ())
        if walking_speed is not None:
            terms.checks.append(Check("speed", "walking speed = the subject's", walking_speed,
                                      walking_speed, "sqrt(g l0)", lambda s: [s.spatiotemporal()["speed"]],
                                      lambda g, p: g.outputs()["speed"], equality=True))
        if not options.enabled:
            return terms
        foot = options.foot_length if options.foot_length is not None else (
            options.foot_length_m / leg_length_m if options.foot_length_m is not None else FOOT_LENGTH)
        # a law's range bound of None: no bound on the parameter itself (the COP displacement
        # check bounds what it moves by a foot)
        ranges: dict[str, tuple[float | None, float | None]] = {}
        if options.param_ranges:
            for law in (config.cop_law, config.touchdown_law):
                ranges.update(law.plausible)
        for name, (lo, hi) in ranges.items():
            if name == "td_angle":
                continue  # the angles the gait lands with, below (also for VBLA)
            for leg in sym_legs:
                if (name, leg) not in free:
                    continue
                terms.checks.append(Check(
                    f"{name}.{leg}", f"{name} of {leg} in its plausible range", lo, hi, "",
                    lambda s, n=name, l=leg: [s.params[(n, l)]],
                    lambda g, p, n=name, l=leg: float(p.get(n, l))))
        td_lo, td_hi = ranges.get("td_angle", (None, None))
        for leg in sym_legs:
            lo, hi = td_lo, td_hi
            if options.td_tolerance is not None and measured_td and leg in measured_td:
                m = float(measured_td[leg])
                lo = m - options.td_tolerance if lo is None else max(lo, m - options.td_tolerance)
                hi = m + options.td_tolerance if hi is None else min(hi, m + options.td_tolerance)
            if lo is None and hi is None:
                continue
            terms.checks.append(Check(
                f"theta_td.{leg}", f"touchdown angle of {leg}", lo, hi, "rad",
                lambda s, l=leg: [s.spatiotemporal()["theta_td"][l]],
                lambda g, p, l=leg: float(g.outputs()["theta_td"][l])))
        if options.cop_displacement and config.cop_law.plausibility:
            for leg in sym_legs:
                terms.checks.append(Check(
                    f"cop_displacement.{leg}", f"COP displacement of {leg} within [0, foot]",
                    COP_TRAVEL_L0.fit_below, foot, "l0", lambda s, l=leg: [s.spatiotemporal()["cop_displacement"][l]],
                    lambda g, p, l=leg: float(g.outputs()["cop_displacement"][l])))
        if options.fy_single_support_min is not None:
            for leg in sym_legs:
                terms.checks.append(Check(
                    f"fy_single_support.{leg}", f"vertical force of {leg} in its own single support",
                    float(options.fy_single_support_min), None, "BW",
                    lambda s, l=leg: single_support_fy(s, l), lambda g, p, l=leg: min_single_support_fy(g, l)))
        if options.com_excursion_max_m is not None:
            terms.checks.append(Check(
                "com_excursion", "COM vertical excursion", None,
                float(options.com_excursion_max_m) / leg_length_m, "l0",
                lambda s: [s.spatiotemporal()["com_excursion"]],
                lambda g, p: float(g.outputs()["com_excursion"])))
        if options.cop_nodes:
            for i, pl in enumerate(config.cop_law.plausibility):
                terms.checks.append(Check(
                    f"cop_node.{i}", pl.label, pl.lower if math.isfinite(pl.lower) else None,
                    pl.upper if math.isfinite(pl.upper) else None, "",
                    lambda s, pl=pl: cop_node_values(s, pl, foot),
                    lambda g, p, pl=pl: _cop_node_numeric(g, pl, foot)))
        return terms

    # ------------------------------------------------------------------ NLP side
    @property
    def constrained(self) -> list[Check]:
        """The checks in the NLP: the equalities (the walking speed), and every check when the
        options say ``constrain``."""
        return [c for c in self.checks if c.equality or self.options.constrain]

    @property
    def key(self) -> tuple:
        """Structure (hashable): the constrained checks and which bounds they have."""
        return tuple((c.key, c.lower is not None, c.upper is not None, c.equality) for c in self.constrained)

    def hook(self, sym) -> None:
        """Add every constrained check to the NLP being built (``sym``: its GaitSymbols), bounds
        as NLP parameters."""
        B = sym.builder
        for c in self.constrained:
            exprs = c.symbolic(sym)
            if not exprs:
                continue
            v = ca.vertcat(*exprs)
            if c.equality:
                b = sym.parameter(_pkey(c.key, "eq"))
                B.constrain(f"plausibility: {c.label}", v - b)
                continue
            if c.lower is not None:
                b = sym.parameter(_pkey(c.key, "lo"))
                B.constrain(f"plausibility: {c.label} (lower bound)", v - b, 0.0, ca.inf)
            if c.upper is not None:
                b = sym.parameter(_pkey(c.key, "hi"))
                B.constrain(f"plausibility: {c.label} (upper bound)", b - v, 0.0, ca.inf)

    def hook_values(self) -> dict[str, float]:
        """The bounds (the NLP parameters of :meth:`hook`)."""
        hv = {}
        for c in self.constrained:
            if c.equality:
                hv[_pkey(c.key, "eq")] = float(c.lower)
                continue
            if c.lower is not None:
                hv[_pkey(c.key, "lo")] = float(c.lower)
            if c.upper is not None:
                hv[_pkey(c.key, "hi")] = float(c.upper)
        return hv

    def relaxed_values(self, gait, params: Params) -> dict[str, float]:
        """Bounds the (template) ``gait`` meets: each bound it violates moved to its value plus
        :data:`RELAX_MARGIN` (relative for bounds away from zero); equalities at its value."""
        hv = self.hook_values()
        for c in self.constrained:
            try:
                v = float(c.numeric(gait, params))
            except (RuntimeError, ValueError, KeyError):
                continue
            m = RELAX_MARGIN * max(1.0, abs(v))
            if c.equality:
                hv[_pkey(c.key, "eq")] = v
                continue
            if c.lower is not None:
                hv[_pkey(c.key, "lo")] = min(float(c.lower), v - m)
            if c.upper is not None:
                hv[_pkey(c.key, "hi")] = max(float(c.upper), v + m)
        return hv

    def margins(self, gait, params: Params) -> dict[str, Any]:
        """Every check on a simulated gait: ``{"checks": [{name, label, value, lower, upper,
        unit, margin, inside}], "inside": all inside, "violated": [names]}`` (margin > 0 inside,
        in the check's unit; a check that cannot be evaluated is listed with value None)."""
        rows, violated = [], []
        for c in self.checks:
            try:
                v = float(c.numeric(gait, params))
            except (RuntimeError, ValueError, KeyError) as exc:
                rows.append({"name": c.key, "label": c.label, "value": None, "lower": c.lower,
                             "upper": c.upper, "unit": c.unit, "margin": None, "inside": None,
                             "note": f"not evaluated: {exc}"})
                continue
            margins = []
            if c.lower is not None:
                margins.append(v - c.lower)
            if c.upper is not None:
                margins.append(c.upper - v)
            margin = -abs(v - c.lower) if c.equality else min(margins)
            tol = MARGIN_TOLERANCE * max(1.0, abs(v))
            inside = bool(margin >= -tol)
            if not inside:
                violated.append(c.key)
            rows.append({"name": c.key, "label": c.label, "value": v, "lower": c.lower,
                         "upper": c.upper, "unit": c.unit, "margin": float(margin), "inside": inside})
        return {"checks": rows, "inside": not violated, "violated": violated,
                "options": self.options.to_dict()}


# ---------------------------------------------------------------------- the quantities
def single_support_fy(sym, leg: str) -> list:
    """Vertical force of ``leg`` at the interior nodes of the NLP's single-support phases on it
    (a symmetric gait: of the stance leg of every single support)."""
    out = []
    for ph, nd in zip(sym.plan.phases, sym.nodes):
        if ph.kind != "SS":
            continue
        st = nd.stances[0]
        if not sym.config.symmetric and sym.plan.stances[st].leg != leg:
            continue
        out += [nd.grf[k][1] for k in range(1, len(nd.t) - 1)]
    return out


def min_single_support_fy(gait, leg: str) -> float:
    """Smallest vertical force of ``leg`` while it is the only leg on the ground (simulated
    gait, one stride from the first apex; a symmetric gait: of either leg)."""
    legs = gait.config.legs if gait.config.symmetric else [leg]
    vals = [ph.fy[lg] for ph in gait.phases for lg in legs if tuple(ph.legs) == (lg,)]
    vals = [v for v in vals if len(v)]
    if not vals:
        raise RuntimeError(f"no single support of leg {leg!r} in the simulated gait")
    return float(min(np.min(v) for v in vals))


def cop_node_values(sym, pl, foot: float) -> list:
    """A COP-law plausibility condition at the interior nodes of every stance of the NLP."""
    out = []
    for ph, nd in zip(sym.plan.phases, sym.nodes):
        for k in range(1, len(nd.t) - 1):
            x = nd.xd[k]
            for j, s in enumerate(nd.stances):
                st = Stance(x[0], x[1], x[2], x[3], nd.cop[k][j], sym.stance_consts[s],
                            cop_speed=nd.cop_speed[k][j] if nd.cop_speed else None)
                out.append(pl.expr(st, foot))
    return out


def _cop_node_numeric(gait, pl, foot: float) -> float:
    """The extreme of a COP-law condition over the simulated stances (progress and speed from
    each leg's stance table); its binding side."""
    vals = []
    for leg in gait.config.legs:
        g = gait.grf(leg)
        for cop, sp in zip(g["cop"].to_numpy(), g["cop_speed"].to_numpy()):
            class _S:  # the fields the built-in conditions read
                progress = float(cop)
                cop_speed = float(sp)
            vals.append(float(pl.expr(_S, foot)))
    if not vals:
        raise RuntimeError("no stance in the simulated gait")
    return min(vals) if math.isfinite(pl.lower) else max(vals)
