"""Parsing and validation of a SPEC section 9 CASE into typed objects.

A CASE is ``{"model", "params", "apex_speed" | "energy", "free", "apex", "subject"}``.  Nothing the
user gave is altered: :attr:`Case.raw` keeps the input as given.  Types, shapes and names are
checked against the shipped JSON Schema (``slipfit/schemas/case.schema.json``,
:func:`slipfit.models.schema.validate`) before anything else; ranges by the parameters' specs;
a ``subject``'s mass and leg length against :mod:`slipfit.models.plausibility` (its warnings in
:attr:`Case.warnings`).
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from . import plausibility
from .params import PARAM_NAMES, ModelConfig, Params
from .schema import validate
from .units import Scale

APEX_KEYS = ("leg", "dx", "y", "vx", "cop_progress", "cop_speed", "theta_td")
GAIT_QUANTITIES = ("apex_speed", "energy")


@dataclass(frozen=True)
class ApexState:
    """State at an apex (vy = 0) relative to the stance leg's COP.

    Parameters
    ----------
    leg : str
        Stance leg.
    dx : float
        x - p, COM ahead of the COP (non-dimensional length).
    y : float
        COM height.
    vx : float
        Forward COM speed (the apex speed).
    cop_progress : float
        p - p(TD) of the stance leg (omega1; tan and omega2 fix it from the law).
    cop_speed : float
        dp/dt of the stance leg (omega1 state; derived for tan and omega2).
    theta_td : float or None
        Touchdown angle of this stance (needed by tan/omega2 under VBLA touchdown).
    """

    leg: str
    dx: float
    y: float
    vx: float
    cop_progress: float = 0.0
    cop_speed: float = 0.0
    theta_td: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in APEX_KEYS}

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], legs: tuple[str, str]) -> "ApexState":
        unknown = set(raw) - set(APEX_KEYS)
        if unknown:
            raise ValueError(f"unknown apex field(s) {sorted(unknown)}; known: {list(APEX_KEYS)}")
        leg = raw.get("leg", legs[0])
        if leg not in legs:
            raise ValueError(f"apex.leg = {leg!r} is not one of the legs {list(legs)}")
        vals: dict[str, Any] = {"leg": leg}
        for key in APEX_KEYS[1:]:
            if key not in raw or raw[key] is None:
                continue
            v = raw[key]
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ValueError(f"apex.{key} must be a finite number, got {v!r}")
            vals[key] = float(v)
        for key in ("dx", "y", "vx"):
            if key not in vals:
                raise ValueError(f"apex.{key} is missing (apex needs dx, y and vx)")
        if vals["y"] <= 0:
            raise ValueError(f"apex.y = {vals['y']!r} must be above the ground (> 0)")
        return cls(**vals)


@dataclass(frozen=True)
class Case:
    """A validated CASE.

    ``gait_quantity`` is ``"apex_speed"`` or ``"energy"``, ``gait_value`` its non-dimensional value;
    ``free`` lists ``"name"`` (both legs), ``"name.LEG"``, or a gait quantity.
    """

    config: ModelConfig
    params: Params
    gait_quantity: str | None
    gait_value: float | None
    free: tuple[str, ...] = ()
    apex: ApexState | None = None
    scale: Scale | None = None
    raw: dict = field(default_factory=dict, compare=False)
    warnings: tuple = field(default=(), compare=False)

    def free_params(self) -> list[tuple[str, str]]:
        """Free model parameters as ``(name, leg)`` pairs (for symmetric gaits the first leg)."""
        out: list[tuple[str, str]] = []
        legs = self.config.legs[:1] if self.config.symmetric else self.config.legs
        for item in self.free:
            if item in GAIT_QUANTITIES:
                continue
            name, _, leg = item.partition(".")
            for lg in ([leg] if leg else legs):
                if (name, lg) not in out:
                    out.append((name, lg))
        return out


def validate_free(free, config: ModelConfig, quantities: tuple[str, ...] = GAIT_QUANTITIES) -> None:
    """Check free entries ``"name"``, ``"name.LEG"`` or a gait quantity against the model;
    raise ValueError naming the entry."""
    for item in free:
        if item in quantities:
            continue
        name, _, leg = item.partition(".")
        if name not in PARAM_NAMES:
            raise ValueError(f"free entry {item!r}: {name!r} is not a parameter {list(PARAM_NAMES)} "
                             f"or a gait quantity {list(quantities)}")
        if name not in config.used_params:
            raise ValueError(f"free entry {item!r}: model cop={config.cop!r}, touchdown="
                             f"{config.touchdown!r} does not use {name!r} (it reads "
                             f"{list(config.used_params)})")
        if leg and leg not in config.legs:
            raise ValueError(f"free entry {item!r}: leg {leg!r} is not one of {list(config.legs)}")
        if leg and config.symmetric:
            raise ValueError(f"free entry {item!r} frees one leg of a symmetric gait; free {name!r}")


def parse_case(case: Mapping[str, Any], *, require_gait: bool = True) -> Case:
    """Validate a CASE dict; raise ValueError (:class:`~slipfit.models.schema.InputError`) naming
    the field and value on bad input."""
    validate(case, "case")
    config = ModelConfig.from_dict(case.get("model"))
    params = Params.from_dict(case.get("params"), config.legs, symmetric=config.symmetric)
    data = config.cop_law.data
    if data is not None and data.name not in params.data:
        raise ValueError(f"params.{data.name} is missing: the {config.cop} COP law needs "
                         f"{data.description}")
    has = [q for q in GAIT_QUANTITIES if case.get(q) is not None]
    if len(has) > 1:
        raise ValueError("give one of apex_speed and energy, not both")
    if require_gait and not has and case.get("apex") is None:
        raise ValueError("the CASE needs apex_speed or energy (or an apex state)")
    gq = has[0] if has else None
    gv = None
    if gq:
        gv = case[gq]
        if not math.isfinite(gv) or gv <= 0:
            raise ValueError(f"{gq} = {gv!r} must be a finite positive number")
        gv = float(gv)
    free = list(case.get("free") or [])
    validate_free(free, config)
    apex = ApexState.from_dict(case["apex"], config.legs) if case.get("apex") is not None else None
    scale = None
    warnings: list[dict[str, str]] = []
    if case.get("subject") is not None:
        sub = case["subject"]
        for key in ("mass_kg", "leg_length_m"):
            if not math.isfinite(sub[key]) or sub[key] <= 0:
                raise ValueError(f"subject.{key} = {sub[key]!r} must be a finite positive number")
        scale = Scale(float(sub["mass_kg"]), float(sub["leg_length_m"]))
        warnings = plausibility.raise_errors(
            plausibility.check_scale(scale.mass_kg, scale.leg_length_m, "subject"))
    return Case(config, params, gq, gv, tuple(free), apex, scale, copy.deepcopy(dict(case)),
                tuple(warnings))
