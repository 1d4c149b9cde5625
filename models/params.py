"""Model configuration and validated parameter sets (SPEC sections 2-5, 9).

Every parameter may differ per leg; a scalar means both legs.  Values are non-dimensional
(SPEC section 1) and angles are in radians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

COP_LAWS = ("fixed", "tan", "omega1", "omega2")
TOUCHDOWN_LAWS = ("angle", "vbla")
PARAM_NAMES = ("k", "k_nl", "td_angle", "d", "n_gamma", "mu", "u_td", "rho")


@dataclass(frozen=True)
class ParamSpec:
    """Meaning, unit kind, default and admissible range of one model parameter.

    ``lower``/``upper`` are hard validity limits (open where ``*_open``); ``fit_bounds`` are the
    bounds the thesis searched, used as NLP bounds when the parameter is free.
    """

    name: str
    kind: str
    default: float
    lower: float
    upper: float
    lower_open: bool
    upper_open: bool
    fit_bounds: tuple[float, float]
    description: str

    def check(self, value: float, where: str) -> None:
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise ValueError(f"parameter {where} must be a finite number, got {value!r}")
        low_bad = value <= self.lower if self.lower_open else value < self.lower
        up_bad = value >= self.upper if self.upper_open else value > self.upper
        if low_bad or up_bad:
            lo = "(" if self.lower_open else "["
            hi = ")" if self.upper_open else "]"
            raise ValueError(
                f"parameter {where} = {value!r} is outside {lo}{self.lower}, {self.upper}{hi} "
                f"({self.description})"
            )


INF = math.inf
PARAM_SPECS: dict[str, ParamSpec] = {
    "k": ParamSpec("k", "stiffness", 20.0, 0.0, INF, True, True, (1.0, 1000.0),
                   "relative leg stiffness k~ = k l0 / (m g)"),
    "k_nl": ParamSpec("k_nl", "stiffness_nl", 0.0, -INF, INF, True, True, (-1000.0, 1000.0),
                      "Duffing stiffness k~nl of F = k~(1-l) + k~nl(1-l)^3 (eq. 3.19)"),
    "td_angle": ParamSpec("td_angle", "angle", math.radians(20.0), 0.0, math.pi / 2, True, True,
                          (math.radians(1.0), math.radians(35.0)),
                          "touchdown angle theta_td from the vertical, rad"),
    "d": ParamSpec("d", "length", 0.15, 0.0, 0.35, True, False, (0.02, 0.35),
                   "COP displacement of the tan law, per leg length"),
    "n_gamma": ParamSpec("n_gamma", "dimensionless", 4.0, 2.0, INF, True, True, (2.1, 4.0),
                         "tan-law shape factor: gamma = 2 pi / (n_gamma d)"),
    "mu": ParamSpec("mu", "length", 0.0, -1.0, INF, True, True, (-0.9, 2.0),
                    "omega2 slope of COP progress against theta, per leg length per rad"),
    "u_td": ParamSpec("u_td", "speed", 0.0, -INF, INF, True, True, (-1.0, 1.0),
                      "omega1 COP speed at touchdown"),
    "rho": ParamSpec("rho", "dimensionless", 0.2, 0.0, 1.0, True, True, (0.01, 0.99),
                     "VBLA ratio of velocity to gravity direction (eq. 4.9)"),
}

#: Parameters each law actually reads (others are carried but unused).
LAW_PARAMS: dict[str, tuple[str, ...]] = {
    "fixed": (),
    "tan": ("d", "n_gamma"),
    "omega1": ("u_td",),
    "omega2": ("mu",),
    "angle": ("td_angle",),
    "vbla": ("rho",),
}


@dataclass(frozen=True)
class ModelConfig:
    """Which laws the gait model uses (SPEC section 9 ``model``).

    Parameters
    ----------
    cop : {"fixed", "tan", "omega1", "omega2"}
        COP law of every stance leg.
    touchdown : {"angle", "vbla"}
        Touchdown law.
    legs : tuple of two str
        Leg names, e.g. ("R", "L") or ("MP", "LP").
    symmetric : bool
        True: identical legs, periodic after one step. False: per-leg parameters, two steps.
    vbla_normalised : bool
        VBLA with the unit velocity vector (default) or the raw velocity (SPEC section 5).
    """

    cop: str = "fixed"
    touchdown: str = "angle"
    legs: tuple[str, str] = ("R", "L")
    symmetric: bool = True
    vbla_normalised: bool = True

    def __post_init__(self) -> None:
        if self.cop not in COP_LAWS:
            raise ValueError(f"model.cop = {self.cop!r} is not a COP law; choose one of {COP_LAWS}")
        if self.touchdown not in TOUCHDOWN_LAWS:
            raise ValueError(
                f"model.touchdown = {self.touchdown!r} is not a touchdown law; choose one of {TOUCHDOWN_LAWS}"
            )
        legs = tuple(self.legs) if not isinstance(self.legs, str) else (self.legs,)
        if len(legs) != 2 or not all(isinstance(l, str) and l for l in legs) or legs[0] == legs[1]:
            raise ValueError(f"model.legs must be two distinct leg names, got {self.legs!r}")
        object.__setattr__(self, "legs", legs)
        if not isinstance(self.symmetric, bool):
            raise ValueError(f"model.symmetric must be true or false, got {self.symmetric!r}")

    @property
    def used_params(self) -> tuple[str, ...]:
        """Names of the parameters this configuration reads."""
        return ("k", "k_nl") + LAW_PARAMS[self.touchdown] + LAW_PARAMS[self.cop]

    def other(self, leg: str) -> str:
        """The other leg's name."""
        a, b = self.legs
        if leg == a:
            return b
        if leg == b:
            return a
        raise ValueError(f"leg {leg!r} is not one of {self.legs}")

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any] | None) -> "ModelConfig":
        raw = dict(raw or {})
        known = {"cop", "touchdown", "legs", "symmetric", "vbla_normalised"}
        unknown = set(raw) - known
        if unknown:
            raise ValueError(f"unknown model field(s) {sorted(unknown)}; known: {sorted(known)}")
        if "legs" in raw:
            raw["legs"] = tuple(raw["legs"])
        return cls(**raw)

    def to_dict(self) -> dict[str, Any]:
        return {"cop": self.cop, "touchdown": self.touchdown, "legs": list(self.legs),
                "symmetric": self.symmetric, "vbla_normalised": self.vbla_normalised}


@dataclass(frozen=True)
class Params:
    """Per-leg parameter values, validated against :data:`PARAM_SPECS`.

    Use :meth:`from_dict` with SPEC-style input (``{name: value or {leg: value}}``).
    ``values[name][leg]`` is always filled for every parameter and both legs (defaults where
    the caller gave nothing).
    """

    legs: tuple[str, str]
    values: dict[str, dict[str, float]] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any] | None, legs: tuple[str, str],
                  symmetric: bool = False) -> "Params":
        raw = dict(raw or {})
        unknown = set(raw) - set(PARAM_NAMES)
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)}; known: {list(PARAM_NAMES)}")
        values: dict[str, dict[str, float]] = {}
        for name in PARAM_NAMES:
            spec = PARAM_SPECS[name]
            given = raw.get(name, spec.default)
            if isinstance(given, Mapping):
                extra = set(given) - set(legs)
                if extra:
                    raise ValueError(f"parameter {name} names leg(s) {sorted(extra)} not in legs {list(legs)}")
                missing = [l for l in legs if l not in given]
                if missing:
                    raise ValueError(f"parameter {name} is missing leg(s) {missing} (given {dict(given)})")
                per = {l: given[l] for l in legs}
            else:
                per = {l: given for l in legs}
            for leg, v in per.items():
                spec.check(v, f"{name}.{leg}")
            per = {l: float(v) for l, v in per.items()}
            if symmetric and len(set(per.values())) > 1:
                raise ValueError(f"model.symmetric is true but parameter {name} differs per leg: {per}")
            values[name] = per
        return cls(tuple(legs), values)

    def get(self, name: str, leg: str) -> float:
        return self.values[name][leg]

    def leg(self, leg: str) -> dict[str, float]:
        """All parameters of one leg as ``{name: value}``."""
        return {n: self.values[n][leg] for n in PARAM_NAMES}

    def replace(self, updates: Mapping[str, Mapping[str, float]]) -> "Params":
        """A copy with ``{name: {leg: value}}`` changed (validated)."""
        new = {n: dict(v) for n, v in self.values.items()}
        for name, per in updates.items():
            for leg, v in per.items():
                PARAM_SPECS[name].check(v, f"{name}.{leg}")
                new[name][leg] = float(v)
        return Params(self.legs, new)

    def to_dict(self, names: tuple[str, ...] | None = None) -> dict[str, Any]:
        """SPEC-style dict: a scalar where both legs agree, else ``{leg: value}``."""
        out: dict[str, Any] = {}
        for name in names or PARAM_NAMES:
            per = self.values[name]
            vals = list(per.values())
            out[name] = vals[0] if all(v == vals[0] for v in vals) else dict(per)
        return out
