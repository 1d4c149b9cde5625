"""Model configuration and validated parameter sets (SPEC sections 2-5, 9).

Every parameter may differ per leg; a scalar means both legs.  Values are non-dimensional
(SPEC section 1) and angles are in radians.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from .laws import COP_LAWS, LAW_DATA, TOUCHDOWN_LAWS, CopLaw, TouchdownLaw, cop_law, touchdown_law
from .paramspec import PARAM_NAMES, PARAM_SPECS, SPRING_PARAMS, ParamSpec

__all__ = ["COP_LAWS", "TOUCHDOWN_LAWS", "PARAM_NAMES", "PARAM_SPECS", "ParamSpec", "ModelConfig",
           "Params"]


@dataclass(frozen=True)
class ModelConfig:
    """Which laws the gait model uses (SPEC section 9 ``model``).

    Parameters
    ----------
    cop : str
        COP law of every stance leg (a name in :data:`slipfit.models.laws.COP_LAWS`).
    touchdown : str
        Touchdown law (a name in :data:`slipfit.models.laws.TOUCHDOWN_LAWS`).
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
        cop_law(self.cop)  # raise ValueError naming the choices
        touchdown_law(self.touchdown)
        legs = tuple(self.legs) if not isinstance(self.legs, str) else (self.legs,)
        if len(legs) != 2 or not all(isinstance(l, str) and l for l in legs) or legs[0] == legs[1]:
            raise ValueError(f"model.legs must be two distinct leg names, got {self.legs!r}")
        object.__setattr__(self, "legs", legs)
        if not isinstance(self.symmetric, bool):
            raise ValueError(f"model.symmetric must be true or false, got {self.symmetric!r}")

    @property
    def cop_law(self) -> CopLaw:
        """The record of the COP law."""
        return COP_LAWS[self.cop]

    @property
    def touchdown_law(self) -> TouchdownLaw:
        """The record of the touchdown law."""
        return TOUCHDOWN_LAWS[self.touchdown]

    @property
    def law_params(self) -> tuple[str, ...]:
        """Names of the parameters the two laws read (COP law first)."""
        return self.cop_law.param_names + self.touchdown_law.param_names

    @property
    def used_params(self) -> tuple[str, ...]:
        """Names of the parameters this configuration reads."""
        return (tuple(s.name for s in SPRING_PARAMS) + self.touchdown_law.param_names
                + self.cop_law.param_names)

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


def _per_leg(given: Any, legs: tuple[str, str], per_leg: bool, what: str,
             detail: str = "") -> dict[str, Any]:
    """``given`` as ``{leg: value}``: a mapping naming every leg (``per_leg``; ValueError naming
    ``what`` and the missing legs), else one value for both legs."""
    if not per_leg:
        return {l: given for l in legs}
    missing = [l for l in legs if l not in given]
    if missing:
        raise ValueError(f"{what} is missing leg(s) {missing}{detail}")
    return {l: given[l] for l in legs}


@dataclass(frozen=True)
class Params:
    """Per-leg parameter values, validated against :data:`PARAM_SPECS`, and the per-leg data
    fields of the COP laws (:data:`slipfit.models.laws.LAW_DATA`, e.g. a measured COP profile).

    Use :meth:`from_dict` with SPEC-style input (``{name: value or {leg: value}}``).
    ``values[name][leg]`` is always filled for every parameter and both legs (defaults where
    the caller gave nothing).  ``data[field][leg]`` keeps a data field as the caller gave it and
    ``data_constants[field][leg]`` its stance constants (:meth:`LawData.parse`).
    """

    legs: tuple[str, str]
    values: dict[str, dict[str, float]] = field(default_factory=dict)
    data: dict[str, dict[str, Any]] = field(default_factory=dict)
    data_constants: dict[str, dict[str, tuple[float, ...]]] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if set(self.data) != set(self.data_constants):
            consts = {name: {leg: LAW_DATA[name].parse(v, f"params.{name}.{leg}") for leg, v in per.items()}
                      for name, per in self.data.items()}
            object.__setattr__(self, "data_constants", consts)

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any] | None, legs: tuple[str, str],
                  symmetric: bool = False) -> "Params":
        raw = dict(raw or {})
        unknown = set(raw) - set(PARAM_NAMES) - set(LAW_DATA)
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)}; known: {list(PARAM_NAMES)}"
                             + (f" and data fields {list(LAW_DATA)}" if LAW_DATA else ""))
        values: dict[str, dict[str, float]] = {}
        for name in PARAM_NAMES:
            spec = PARAM_SPECS[name]
            given = raw.get(name, spec.default)
            if isinstance(given, Mapping):
                extra = set(given) - set(legs)
                if extra:
                    raise ValueError(f"parameter {name} names leg(s) {sorted(extra)} not in legs {list(legs)}")
            per = _per_leg(given, legs, isinstance(given, Mapping), f"parameter {name}",
                           f" (given {dict(given)})" if isinstance(given, Mapping) else "")
            for leg, v in per.items():
                spec.check(v, f"{name}.{leg}")
            per = {l: float(v) for l, v in per.items()}
            if symmetric and len(set(per.values())) > 1:
                raise ValueError(f"model.symmetric is true but parameter {name} differs per leg: {per}")
            values[name] = per
        data: dict[str, dict[str, Any]] = {}
        for name in LAW_DATA:
            if name not in raw:
                continue
            given = raw[name]
            per_leg = isinstance(given, Mapping) and given and set(given) <= set(legs)
            per = _per_leg(given, legs, bool(per_leg), f"params.{name}")
            if symmetric and per_leg and per[legs[0]] != per[legs[1]]:
                raise ValueError(f"model.symmetric is true but params.{name} differs per leg")
            data[name] = per
        return cls(tuple(legs), values, data)

    def get(self, name: str, leg: str) -> float:
        return self.values[name][leg]

    def leg(self, leg: str) -> dict[str, float]:
        """All parameters of one leg as ``{name: value}``."""
        return {n: per[leg] for n, per in self.values.items()}

    def leg_data(self, name: str, leg: str) -> tuple[float, ...]:
        """Stance constants of data field ``name`` for ``leg`` (ValueError if the field is missing)."""
        try:
            return self.data_constants[name][leg]
        except KeyError:
            raise ValueError(f"params.{name} is missing ({LAW_DATA[name].description})") from None

    def replace(self, updates: Mapping[str, Mapping[str, float]]) -> "Params":
        """A copy with ``{name: {leg: value}}`` changed (validated); data fields are kept."""
        new = {n: dict(v) for n, v in self.values.items()}
        for name, per in updates.items():
            for leg, v in per.items():
                PARAM_SPECS[name].check(v, f"{name}.{leg}")
                new[name][leg] = float(v)
        return self.with_values(new)

    def with_values(self, values: Mapping[str, Mapping[str, float]]) -> "Params":
        """A copy with all scalar values replaced by ``values`` (not validated; data kept)."""
        return Params(self.legs, {n: dict(v) for n, v in values.items()}, self.data, self.data_constants)

    def to_dict(self, names: tuple[str, ...] | None = None) -> dict[str, Any]:
        """SPEC-style dict: a scalar where both legs agree, else ``{leg: value}``; data fields as
        given (one value where both legs share it)."""
        out: dict[str, Any] = {}
        for name in names or tuple(self.values):
            per = self.values[name]
            vals = list(per.values())
            out[name] = vals[0] if all(v == vals[0] for v in vals) else dict(per)
        if names is None:
            for name, per in self.data.items():
                vals = list(per.values())
                out[name] = vals[0] if all(v == vals[0] for v in vals) else dict(per)
        return out
