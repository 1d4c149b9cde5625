"""Model parameters: one :class:`ParamSpec` per parameter, in one registry (SPEC sections 2-5, 9).

The leg spring's parameters (``k``, ``k_nl``) are registered here; every COP and touchdown law
registers its own with its record (:mod:`slipfit.models.laws`).  :data:`PARAM_SPECS` is the live
registry (name -> spec, in registration order, which is also the order of the NLP's parameter
vector); :data:`PARAM_NAMES` is a live view of its keys.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .units import SI_UNITS, Scale


@dataclass(frozen=True)
class ParamSpec:
    """Meaning, unit kind, default and admissible range of one model parameter.

    Parameters
    ----------
    name : str
        Name in a CASE's ``params`` (SPEC section 9).
    kind : str
        Unit kind of :data:`slipfit.models.units.SI_UNITS` (the value is non-dimensional).
    default : float
        Value when the CASE gives none.
    lower, upper : float
        Hard validity limits, open where ``lower_open``/``upper_open``.
    fit_bounds : (float, float)
        Bounds the thesis searched; the NLP's bounds when the parameter is free.
    description : str
        One line with the symbol and its unit.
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

    def __post_init__(self) -> None:
        if self.kind not in SI_UNITS:
            raise ValueError(f"parameter {self.name!r}: unknown unit kind {self.kind!r}; known: "
                             f"{sorted(SI_UNITS)}")

    def check(self, value: float, where: str) -> None:
        """Raise ValueError naming ``where`` unless ``value`` is a finite admissible number."""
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

    @property
    def si_unit(self) -> str:
        """SI unit of the parameter (from its unit kind)."""
        return SI_UNITS[self.kind]

    def to_si(self, value, scale: Scale):
        """Non-dimensional ``value`` (scalar or ``{leg: value}``) in SI units of ``scale``."""
        return scale.to_si(value, self.kind)


INF = math.inf

#: The live parameter registry: name -> :class:`ParamSpec`, in registration order.
PARAM_SPECS: dict[str, ParamSpec] = {}
#: Live view of the registered parameter names (iterable, supports ``in`` and ``len``).
PARAM_NAMES = PARAM_SPECS.keys()


def register_param(spec: ParamSpec) -> ParamSpec:
    """Add ``spec`` to :data:`PARAM_SPECS` (a spec already registered under its name must be equal)."""
    old = PARAM_SPECS.get(spec.name)
    if old is not None and old != spec:
        raise ValueError(f"parameter {spec.name!r} is already registered with another spec: {old}")
    PARAM_SPECS[spec.name] = spec
    return spec


#: Parameters of the leg spring, read by every law (eq. 3.19).
SPRING_PARAMS: tuple[ParamSpec, ...] = (
    register_param(ParamSpec("k", "stiffness", 20.0, 0.0, INF, True, True, (1.0, 1000.0),
                             "relative leg stiffness k~ = k l0 / (m g)")),
    register_param(ParamSpec("k_nl", "stiffness_nl", 0.0, -INF, INF, True, True, (-1000.0, 1000.0),
                             "Duffing stiffness k~nl of F = k~(1-l) + k~nl(1-l)^3 (eq. 3.19)")),
)

#: Leg-spring values of a fit's template gait and the region of its quasi-random starts where
#: walking gaits exist on a fit's mesh (the laws' own values are in their records).
SPRING_TEMPLATE: dict[str, float] = {"k": 20.0}
SPRING_WALKING_BOX: dict[str, tuple[float, float]] = {"k": (5.0, 100.0)}
