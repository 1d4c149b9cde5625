"""Non-dimensional units of the SLIP model and their SI conversions (SPEC section 1).

All model equations use m = 1, l0 = 1, g = 1.  A :class:`Scale` built from a subject's mass and
leg length converts every kind of quantity both ways.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

G = 9.81
"""Gravitational acceleration in m/s^2 (SPEC section 1)."""

#: Kinds of quantity and the SI unit their non-dimensional value converts to.
SI_UNITS: dict[str, str] = {
    "time": "s",
    "length": "m",
    "speed": "m/s",
    "acceleration": "m/s^2",
    "force": "N",
    "stiffness": "N/m",
    "stiffness_nl": "N/m^3",
    "power": "W",
    "energy": "J",
    "frequency": "1/s",
    "angle": "rad",
    "length_per_angle": "m/rad",
    "dimensionless": "1",
    "percent": "%",
    "cadence": "steps/min",
}

#: Names of the non-dimensional unit of every kind (SPEC section 1).
ND_UNITS: dict[str, str] = {
    "time": "sqrt(l0/g)",
    "length": "l0",
    "speed": "sqrt(g l0)",
    "acceleration": "g",
    "force": "m g",
    "stiffness": "m g / l0",
    "stiffness_nl": "m g / l0^3",
    "power": "m g sqrt(g l0)",
    "energy": "m g l0",
    "frequency": "sqrt(g/l0)",
    "angle": "rad",
    "length_per_angle": "l0/rad",
    "dimensionless": "1",
    "percent": "%",
    "cadence": "sqrt(g/l0)",
}


@dataclass(frozen=True)
class Scale:
    """SI scaling of one subject.

    Parameters
    ----------
    mass_kg : float
        Body mass in kg (> 0).
    leg_length_m : float
        Uncompressed leg length l0 in m (> 0).
    """

    mass_kg: float
    leg_length_m: float

    def __post_init__(self) -> None:
        for name in ("mass_kg", "leg_length_m"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a finite positive number, got {value!r}")

    def factor(self, kind: str) -> float:
        """SI value of one non-dimensional unit of ``kind`` (see :data:`SI_UNITS`)."""
        m, l0 = self.mass_kg, self.leg_length_m
        t = math.sqrt(l0 / G)
        v = math.sqrt(G * l0)
        factors = {
            "time": t,
            "length": l0,
            "speed": v,
            "acceleration": G,
            "force": m * G,
            "stiffness": m * G / l0,
            "stiffness_nl": m * G / l0**3,
            "power": m * G * v,
            "energy": m * G * l0,
            "frequency": 1.0 / t,
            "angle": 1.0,
            "length_per_angle": l0,
            "dimensionless": 1.0,
            "percent": 1.0,
            "cadence": 60.0 / t,
        }
        try:
            return factors[kind]
        except KeyError:
            raise ValueError(f"unknown quantity kind {kind!r}; known: {sorted(factors)}") from None

    def to_si(self, value, kind: str):
        """Non-dimensional ``value`` (scalar, array or ``{leg: value}``) to SI."""
        f = self.factor(kind)
        if isinstance(value, dict):
            return {k: v * f for k, v in value.items()}
        return value * f

    def from_si(self, value, kind: str):
        """SI ``value`` (scalar, array or ``{leg: value}``) to non-dimensional."""
        f = self.factor(kind)
        if isinstance(value, dict):
            return {k: v / f for k, v in value.items()}
        return value / f
