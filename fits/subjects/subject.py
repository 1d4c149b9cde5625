"""A subject to fit: body scale, measured targets and curves (SPEC sections 1, 6 and 9).

A subject is the SI-side input of ``slipfit fit``::

    {"id": "S1", "mass_kg": 73.7, "leg_length_m": 1.08, "legs": ["MP", "LP"],
     "speed_mps": 1.22,
     "targets": {"step_length": {"MP": 0.64, "LP": 0.61}, "cadence": {"MP": 103.45, "LP": 122.45}},
     "grf": {"MP": {"t": [...], "fx": [...], "fy": [...], "unit": "N"}},
     "power": {"MP": {"t": [...], "p": [...], "p_vertical": [...], "unit": "W"}},
     "spread": {"step_length": {"MP": 0.02}},              # SD of each target (optional)
     "model": {...}, "params": {...}, "free": [...],      # as in a CASE, passed through untouched
     "provenance": {...}}

Targets
    ``{output name: {leg: value}}`` for the per-leg outputs of
    :data:`slipfit.models.outputs.OUTPUT_KINDS` and for ``cadence`` (steps/min), ``{output: value}``
    for per-gait outputs; SI units (s, m, m/s, N, rad, %, 1/s, J).  Outputs keyed by the LEADING
    leg of a step: double_support, step_time, step_length, step_frequency, double_support_pct and
    cadence.  A per-leg dict may name one leg only.
Curves (``grf``, ``power``), per leg
    ``t``: time from that leg's touchdown in s (``"axis": "time"``, the default) or, for curves
    published only on a gait-cycle axis, percent of the gait cycle 0-100
    (``"axis": "gait_cycle_pct"``).  ``t`` is strictly increasing and the curve spans one stance:
    its last sample is lift-off.  GRF: ``fx``/``fy`` (at least one) in ``"N"`` or ``"BW"`` (body
    weights).  Power: ``p`` (total, eq. 3.17) and/or ``p_vertical`` (Fy vy, eq. 4.8) in ``"W"``,
    ``"W/kg"`` or ``"BW*sqrt(g*l0)"`` (the model's power unit m g sqrt(g l0)).

Spread
    ``spread`` mirrors ``targets`` (same names and legs, a subset): the standard deviation of each
    target in its SI unit, e.g. stride to stride or across the trials of a condition (``slipfit
    ingest``, ``slipfit ingest-dir``).  A fit weighs a target by its relative spread when the
    subject has one (:mod:`slipfit.fits.fitting.objective`).  A curve may carry its own spread:
    ``fx_sd``/``fy_sd`` (``p_sd``/``p_vertical_sd``) beside the values and ``n_stances``, the
    number of stances averaged.  ``spread.speed`` is the SD of ``speed_mps`` (m/s), the walking
    speed, when it is not a target by name.  The confidence intervals of a fit
    (:mod:`slipfit.fits.fitting.uncertainty`) take each datum's SD from here.

The object never aliases or alters what the caller passed: every mutable input is deep-copied.

Validation: :meth:`Subject.from_dict` checks types, shapes and names against the shipped JSON
Schema (``slipfit/schemas/subject.schema.json``); every construction checks values (positive,
finite, increasing curves, known legs) and the ranges of walking
(:mod:`slipfit.models.plausibility`: Froude number of the walking speed, steps against the leg
length, times on one foot against the speed, GRF against body weight).  An impossible value is
a ValueError naming the field and value; an unusual one a named warning in
:attr:`Subject.warnings` (``[{"code", "field", "message"}]``), reported with every fit.
"""
from __future__ import annotations

import copy
import json
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from slipfit.models import plausibility
from slipfit.models.schema import validate
from slipfit.models.units import Scale

from .targets import (CURVE_AXES, CURVE_FIELDS, GRF_UNITS, NONNEGATIVE_TARGETS, PERCENT_TARGETS,
                      POSITIVE_TARGETS, POWER_UNITS, TARGET_KINDS, TARGET_SI_UNITS)

_FIELDS = ("id", "mass_kg", "leg_length_m", "legs", "speed_mps", "targets", "spread", "grf",
           "power", "model", "params", "free", "provenance")

#: Descriptive columns of a tidy trial table (``slipfit ingest-dir``): kept in
#: ``provenance["study"]`` by :meth:`Subject.from_row`.
STUDY_COLUMNS = ("subject", "condition", "trial")


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _finite(v: Any, where: str) -> float:
    if not _is_number(v) or not math.isfinite(float(v)):
        raise ValueError(f"{where} must be a finite number, got {v!r}")
    return float(v)


def _positive(v: Any, where: str) -> float:
    x = _finite(v, where)
    if x <= 0:
        raise ValueError(f"{where} must be > 0, got {v!r}")
    return x


def _check_target_value(name: str, v: Any, where: str) -> float:
    x = _finite(v, where)
    if name in POSITIVE_TARGETS and x <= 0:
        raise ValueError(f"{where} = {v!r} must be > 0 ({TARGET_SI_UNITS[name]})")
    if name in PERCENT_TARGETS and not 0 < x <= 100:
        raise ValueError(f"{where} = {v!r} must be a percentage in (0, 100]")
    if name in NONNEGATIVE_TARGETS and x < 0:
        raise ValueError(f"{where} = {v!r} must be >= 0")
    return x


def _float_list(values: Any, where: str) -> list[float]:
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
        raise ValueError(f"{where} must be a sequence of numbers, got {values!r}")
    out = []
    for i, v in enumerate(list(values)):
        if isinstance(v, np.generic):
            v = v.item()
        if not _is_number(v) or not math.isfinite(float(v)):
            raise ValueError(f"{where}[{i}] must be a finite number, got {v!r}")
        out.append(float(v))
    return out


def _param_cell(key: str, value: Any) -> Any:
    """A ``params.<name>`` cell: a number, or JSON text of a per-leg value."""
    if not isinstance(value, str):
        return value
    try:
        return float(value)
    except ValueError:
        pass
    try:
        return json.loads(value)
    except ValueError:
        raise ValueError(f"column {key}: {value!r} is neither a number nor JSON text") from None


@dataclass
class Subject:
    """One subject: scale, legs, SI targets, optional curves and CASE fragments.

    Construct with :meth:`from_dict` (or directly; both validate).  See the module docstring
    for the format.  ``model``, ``params`` and ``free`` are carried untouched for the fitter.
    """

    id: str = "subject"
    mass_kg: float | None = None
    leg_length_m: float | None = None
    legs: tuple[str, str] | None = None
    speed_mps: float | None = None
    targets: dict[str, Any] = field(default_factory=dict)
    grf: dict[str, dict[str, Any]] | None = None
    power: dict[str, dict[str, Any]] | None = None
    spread: dict[str, Any] | None = None
    model: dict[str, Any] | None = None
    params: dict[str, Any] | None = None
    free: list[str] | None = None
    provenance: dict[str, Any] | None = None
    #: Named plausibility warnings of the data (set by the validation; not part of the input).
    warnings: list[dict[str, str]] = field(default_factory=list, init=False, repr=False,
                                           compare=False)

    # ------------------------------------------------------------------ validation
    def __post_init__(self) -> None:
        for name in ("targets", "spread", "grf", "power", "model", "params", "free", "provenance"):
            object.__setattr__(self, name, copy.deepcopy(getattr(self, name)))
        if isinstance(self.id, numbers.Integral) and not isinstance(self.id, bool):
            self.id = str(self.id)
        if not isinstance(self.id, str) or not self.id:
            raise ValueError(f"id must be a non-empty string, got {self.id!r}")
        if self.mass_kg is None:
            raise ValueError("mass_kg is missing (the subject's body mass in kg)")
        if self.leg_length_m is None:
            raise ValueError("leg_length_m is missing (the subject's leg length l0 in m)")
        self.mass_kg = _positive(self.mass_kg, "mass_kg")
        self.leg_length_m = _positive(self.leg_length_m, "leg_length_m")
        if self.speed_mps is not None:
            self.speed_mps = _positive(self.speed_mps, "speed_mps")
        self._check_legs()
        self._check_targets()
        self._check_spread()
        for kind in ("grf", "power"):
            self._check_curves(kind)
        if self.model is not None and not isinstance(self.model, dict):
            raise ValueError(f"model must be an object, got {self.model!r}")
        if self.params is not None and not isinstance(self.params, dict):
            raise ValueError(f"params must be an object, got {self.params!r}")
        if self.free is not None:
            if isinstance(self.free, str) or not isinstance(self.free, (list, tuple)) or not all(
                    isinstance(f, str) for f in self.free):
                raise ValueError(f"free must be a list of names, got {self.free!r}")
            self.free = list(self.free)
        if self.provenance is not None and not isinstance(self.provenance, dict):
            raise ValueError(f"provenance must be an object, got {self.provenance!r}")
        self.warnings = plausibility.raise_errors(self._plausibility())

    def _plausibility(self) -> list:
        """Findings of :mod:`slipfit.models.plausibility` on the scale, targets and curves."""
        out = plausibility.check_scale(self.mass_kg, self.leg_length_m)
        out += plausibility.check_subject_targets(
            self.targets, mass_kg=self.mass_kg, leg_length_m=self.leg_length_m,
            speed_mps=self.speed_mps, legs=self.legs)
        for leg, curve in (self.grf or {}).items():
            out += plausibility.check_grf_curve(curve, self.mass_kg, f"grf.{leg}")
        return out

    def _check_legs(self) -> None:
        legs = self.legs
        model_legs = (self.model or {}).get("legs") if isinstance(self.model, dict) else None
        if legs is None:
            legs = model_legs if model_legs is not None else ("R", "L")
        if isinstance(legs, str) or not hasattr(legs, "__len__"):
            raise ValueError(f"legs must be two distinct leg names, got {legs!r}")
        legs = tuple(legs)
        if (len(legs) != 2 or not all(isinstance(l, str) and l for l in legs)
                or legs[0] == legs[1]):
            raise ValueError(f"legs must be two distinct leg names, got {list(legs)!r}")
        for l in legs:
            if "." in l or "," in l:
                raise ValueError(f"legs: leg name {l!r} must not contain '.' or ','")
        if model_legs is not None and tuple(model_legs) != legs:
            raise ValueError(f"legs = {list(legs)} differ from model.legs = {list(model_legs)}")
        self.legs = legs

    def _check_targets(self) -> None:
        if self.targets is None:
            self.targets = {}
        if not isinstance(self.targets, dict):
            raise ValueError(f"targets must be an object {{output: value}}, got {self.targets!r}")
        clean: dict[str, Any] = {}
        for name, value in self.targets.items():
            if name not in TARGET_KINDS:
                raise ValueError(
                    f"targets.{name}: unknown target name {name!r}; known: {sorted(TARGET_KINDS)}")
            per_leg = TARGET_KINDS[name][1]
            if per_leg:
                if not isinstance(value, Mapping) or not value:
                    raise ValueError(
                        f"targets.{name} is per leg and must be {{leg: value}}, got {value!r}")
                clean[name] = {}
                for leg, v in value.items():
                    if leg not in self.legs:
                        raise ValueError(
                            f"targets.{name}.{leg}: leg {leg!r} is not one of {list(self.legs)}")
                    clean[name][leg] = _check_target_value(name, v, f"targets.{name}.{leg}")
            else:
                if isinstance(value, Mapping):
                    raise ValueError(
                        f"targets.{name} is per gait and must be a number, got {value!r}")
                clean[name] = _check_target_value(name, value, f"targets.{name}")
        if "cadence" in clean and "step_frequency" in clean:
            raise ValueError("targets: give cadence or step_frequency, not both")
        self.targets = clean

    def _check_spread(self) -> None:
        if self.spread is None:
            return
        if not isinstance(self.spread, dict):
            raise ValueError(f"spread must be an object {{target: SD}}, got {self.spread!r}")
        clean: dict[str, Any] = {}
        for name, value in self.spread.items():
            # the walking speed's SD may be given beside speed_mps (not a target by name)
            walking = name == "speed" and name not in self.targets and bool(self.speed_mps)
            if name not in self.targets and not walking:
                raise ValueError(f"spread.{name}: no target {name!r} to be the spread of "
                                 f"(targets: {sorted(self.targets)})")
            tv = self.speed_mps if walking else self.targets[name]
            if isinstance(tv, dict):
                if not isinstance(value, Mapping):
                    raise ValueError(f"spread.{name} is per leg like its target, got {value!r}")
                clean[name] = {}
                for leg, v in value.items():
                    if leg not in tv:
                        raise ValueError(f"spread.{name}.{leg}: targets.{name} has no leg {leg!r}")
                    x = _finite(v, f"spread.{name}.{leg}")
                    if x < 0:
                        raise ValueError(f"spread.{name}.{leg} = {v!r} must be >= 0 (an SD)")
                    clean[name][leg] = x
            else:
                if isinstance(value, Mapping):
                    raise ValueError(f"spread.{name} is per gait like its target, got {value!r}")
                x = _finite(value, f"spread.{name}")
                if x < 0:
                    raise ValueError(f"spread.{name} = {value!r} must be >= 0 (an SD)")
                clean[name] = x
        self.spread = clean

    def _check_curves(self, kind: str) -> None:
        curves = getattr(self, kind)
        if curves is None:
            return
        if not isinstance(curves, dict):
            raise ValueError(f"{kind} must be {{leg: curve}}, got {curves!r}")
        units = GRF_UNITS if kind == "grf" else POWER_UNITS
        value_fields = CURVE_FIELDS[kind]
        allowed = {"t", "unit", "axis", "n_stances", *value_fields,
                   *(f"{f}_sd" for f in value_fields)}
        clean = {}
        for leg, curve in curves.items():
            where = f"{kind}.{leg}"
            if leg not in self.legs:
                raise ValueError(f"{where}: leg {leg!r} is not one of {list(self.legs)}")
            if not isinstance(curve, Mapping):
                raise ValueError(f"{where} must be an object, got {curve!r}")
            unknown = set(curve) - allowed
            if unknown:
                raise ValueError(f"{where}: unknown field(s) {sorted(unknown)}; known: {sorted(allowed)}")
            if "t" not in curve:
                raise ValueError(f"{where}.t is missing")
            unit = curve.get("unit")
            if unit not in units:
                raise ValueError(f"{where}.unit = {unit!r} is not a known unit; choose one of {list(units)}")
            axis = curve.get("axis", "time")
            if axis not in CURVE_AXES:
                raise ValueError(f"{where}.axis = {axis!r}; choose one of {list(CURVE_AXES)}")
            t = _float_list(curve["t"], f"{where}.t")
            if len(t) < 2:
                raise ValueError(f"{where}.t needs at least 2 samples, got {len(t)}")
            if any(b <= a for a, b in zip(t, t[1:])):
                i = next(i for i, (a, b) in enumerate(zip(t, t[1:])) if b <= a)
                raise ValueError(f"{where}.t must be strictly increasing: t[{i}] = {t[i]!r}, "
                                 f"t[{i + 1}] = {t[i + 1]!r}")
            if t[0] < 0:
                raise ValueError(f"{where}.t[0] = {t[0]!r}: times are counted from touchdown (>= 0)")
            if axis == "gait_cycle_pct" and t[-1] > 100:
                raise ValueError(f"{where}.t[-1] = {t[-1]!r} exceeds 100 % of the gait cycle")
            out: dict[str, Any] = {"t": t}
            present = [f for f in value_fields if f in curve and curve[f] is not None]
            if not present:
                raise ValueError(f"{where} needs at least one of {list(value_fields)}")
            for f in present:
                vals = _float_list(curve[f], f"{where}.{f}")
                if len(vals) != len(t):
                    raise ValueError(f"{where}.{f} has {len(vals)} samples but {where}.t has {len(t)}")
                out[f] = vals
            for f in value_fields:
                if curve.get(f"{f}_sd") is None:
                    continue
                if f not in present:
                    raise ValueError(f"{where}.{f}_sd is given without {where}.{f}")
                sd = _float_list(curve[f"{f}_sd"], f"{where}.{f}_sd")
                if len(sd) != len(t) or min(sd) < 0:
                    raise ValueError(f"{where}.{f}_sd must be {len(t)} values >= 0 (an SD per sample)")
                out[f"{f}_sd"] = sd
            if curve.get("n_stances") is not None:
                n = curve["n_stances"]
                if not (isinstance(n, numbers.Integral) and not isinstance(n, bool) and n >= 1):
                    raise ValueError(f"{where}.n_stances = {n!r} must be a whole number >= 1")
                out["n_stances"] = int(n)
            out["unit"] = unit
            if "axis" in curve:
                out["axis"] = axis
            clean[leg] = out
        setattr(self, kind, clean)

    # ------------------------------------------------------------------ (de)serialisation
    @classmethod
    def from_dict(cls, raw: Mapping[str, Any]) -> "Subject":
        """Validate a subject dict (SPEC section 9); the dict is not altered."""
        validate(raw, "subject")
        kwargs = copy.deepcopy(dict(raw))
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; optional fields that are not set are left out."""
        out: dict[str, Any] = {"id": self.id, "mass_kg": self.mass_kg,
                               "leg_length_m": self.leg_length_m, "legs": list(self.legs)}
        if self.speed_mps is not None:
            out["speed_mps"] = self.speed_mps
        out["targets"] = copy.deepcopy(self.targets)
        for name in ("spread", "grf", "power", "model", "params", "free", "provenance"):
            value = getattr(self, name)
            if value is not None:
                out[name] = copy.deepcopy(value)
        return out

    @classmethod
    def from_json(cls, path: str | Path) -> "Subject":
        """Read a subject JSON file."""
        with open(path, encoding="utf-8") as fh:
            return cls.from_dict(json.load(fh))

    def to_json(self, path: str | Path | None = None, indent: int = 2) -> str:
        """JSON text of :meth:`to_dict`; also written to ``path`` when given."""
        text = json.dumps(self.to_dict(), indent=indent)
        if path is not None:
            Path(path).write_text(text + "\n", encoding="utf-8")
        return text

    def to_row(self):
        """One flat :class:`pandas.Series`.

        Columns: ``id``, ``mass_kg``, ``leg_length_m``, ``legs`` ("MP,LP"), ``speed_mps``,
        ``target.<name>.<leg>`` / ``target.<name>``, ``spread.<name>.<leg>`` / ``spread.<name>``,
        ``params.<name>.<leg>`` / ``params.<name>`` (non-numeric parameter values as JSON text),
        and JSON text columns ``model``, ``free``, ``grf``, ``power``, ``provenance``.  Rows of
        several subjects stack into a DataFrame; NaN cells mean "absent" in :meth:`from_row`.
        """
        import pandas as pd

        row: dict[str, Any] = {"id": self.id, "mass_kg": self.mass_kg,
                               "leg_length_m": self.leg_length_m, "legs": ",".join(self.legs),
                               "speed_mps": self.speed_mps if self.speed_mps is not None else math.nan}
        for name, value in self.targets.items():
            if isinstance(value, dict):
                for leg, v in value.items():
                    row[f"target.{name}.{leg}"] = v
            else:
                row[f"target.{name}"] = value
        for name, value in (self.spread or {}).items():
            if isinstance(value, dict):
                for leg, v in value.items():
                    row[f"spread.{name}.{leg}"] = v
            else:
                row[f"spread.{name}"] = value
        for name, value in (self.params or {}).items():
            if _is_number(value):
                row[f"params.{name}"] = value
            elif isinstance(value, dict) and value and all(_is_number(v) for v in value.values()):
                for leg, v in value.items():
                    row[f"params.{name}.{leg}"] = v
            else:
                row[f"params.{name}"] = json.dumps(value)
        for name in ("model", "free", "grf", "power", "provenance"):
            value = getattr(self, name)
            if value is not None:
                row[name] = json.dumps(value)
        return pd.Series(row, dtype=object)

    @classmethod
    def from_row(cls, row) -> "Subject":
        """Inverse of :meth:`to_row` (a Series or any mapping of flat columns).

        A tidy trial table (``slipfit ingest-dir``) may add the columns :data:`STUDY_COLUMNS`
        (kept as ``provenance["study"]``) and ``source.<name>[.<leg>]`` (where each target came
        from; kept as ``provenance["sources"]``)."""
        items = dict(row.items()) if hasattr(row, "items") else dict(row)

        def absent(v: Any) -> bool:
            return v is None or (isinstance(v, float) and math.isnan(v)) or (
                isinstance(v, np.floating) and np.isnan(v))

        def plain(v: Any) -> Any:
            return v.item() if isinstance(v, np.generic) else v

        def number(key: str, v: Any) -> Any:
            # a column with one bad cell is read as text in every row: convert cell by cell, so
            # the error names the cell that is bad, not the first row
            if isinstance(v, str):
                try:
                    return float(v)
                except ValueError:
                    raise ValueError(f"column {key}: {v!r} is not a number") from None
            return v

        raw: dict[str, Any] = {}
        targets: dict[str, Any] = {}
        spread: dict[str, Any] = {}
        params: dict[str, Any] = {}
        study: dict[str, Any] = {}
        sources: dict[str, Any] = {}
        for key, value in items.items():
            value = plain(value)
            if absent(value):
                continue
            key = str(key)
            if key.split(".")[0] in ("target", "spread") or (key.startswith("params.")
                                                              and key.count(".") == 2) \
                    or key in ("mass_kg", "leg_length_m", "speed_mps"):
                value = number(key, value)
            if key.split(".")[0] in ("target", "spread", "source"):
                kind = key.split(".")[0]
                dest = {"target": targets, "spread": spread, "source": sources}[kind]
                parts = key.split(".")
                if len(parts) == 2:
                    dest[parts[1]] = value
                elif len(parts) == 3:
                    dest.setdefault(parts[1], {})[parts[2]] = value
                else:
                    raise ValueError(f"column {key!r}: expected {kind}.<name> or {kind}.<name>.<leg>")
            elif key in STUDY_COLUMNS:
                study[key] = str(value)
            elif key.startswith("params."):
                parts = key.split(".")
                if len(parts) == 2:
                    params[parts[1]] = _param_cell(key, value)
                elif len(parts) == 3:
                    params.setdefault(parts[1], {})[parts[2]] = value
                else:
                    raise ValueError(f"column {key!r}: expected params.<name> or params.<name>.<leg>")
            elif key == "legs":
                raw["legs"] = value.split(",") if isinstance(value, str) else list(value)
            elif key in ("model", "free", "grf", "power", "provenance"):
                try:
                    raw[key] = json.loads(value) if isinstance(value, str) else value
                except ValueError as exc:
                    raise ValueError(f"column {key}: not JSON text ({exc})") from None
            elif key in ("id", "mass_kg", "leg_length_m", "speed_mps"):
                raw[key] = value
            else:
                raise ValueError(f"unknown column {key!r} in a subject row")
        raw["targets"] = targets
        if spread:
            raw["spread"] = spread
        if params:
            raw["params"] = params
        if study or sources:
            prov = dict(raw.get("provenance") or {})
            if study:
                prov["study"] = {**dict(prov.get("study") or {}), **study}
            if sources:
                prov["sources"] = {**dict(prov.get("sources") or {}), **sources}
            raw["provenance"] = prov
        return cls.from_dict(raw)

    # ------------------------------------------------------------------ model units
    @property
    def scale(self) -> Scale:
        """SI <-> non-dimensional scaling of this subject."""
        return Scale(self.mass_kg, self.leg_length_m)

    def nondimensional_targets(self) -> dict[str, Any]:
        """Targets in model units (SPEC section 1).

        Times / sqrt(l0/g), lengths / l0, speeds / sqrt(g l0), forces / (m g), energies /
        (m g l0); percentages and angles unchanged; ``cadence`` (steps/min) becomes
        ``step_frequency`` = cadence / 60 * sqrt(l0/g) (per leading leg).
        """
        sc = self.scale
        out: dict[str, Any] = {}
        for name, value in self.targets.items():
            if name == "cadence":
                t_unit = sc.factor("time")
                out["step_frequency"] = {leg: v / 60.0 * t_unit for leg, v in value.items()}
                continue
            kind = TARGET_KINDS[name][0]
            out[name] = sc.from_si(dict(value) if isinstance(value, dict) else value, kind)
        return out

    def _nondimensional_curves(self, kind: str) -> dict[str, dict[str, Any]]:
        curves = getattr(self, kind) or {}
        sc = self.scale
        out = {}
        for leg, c in curves.items():
            t = np.asarray(c["t"], dtype=float)
            axis = c.get("axis", "time")
            unit = c["unit"]
            if kind == "grf":
                f = 1.0 if unit == "BW" else sc.factor("force")
            else:
                f = {"BW*sqrt(g*l0)": 1.0, "W": sc.factor("power"),
                     "W/kg": sc.factor("power") / sc.mass_kg}[unit]
            entry: dict[str, Any] = {"s": t / t[-1], "axis": axis}
            for name in CURVE_FIELDS[kind]:
                entry[name] = np.asarray(c[name], dtype=float) / f if name in c else None
            if axis == "time":
                entry["stance_time"] = float(t[-1]) / sc.factor("time")
                entry["stance_pct"] = None
            else:
                entry["stance_time"] = None
                entry["stance_pct"] = float(t[-1])
            out[leg] = entry
        return out

    def nondimensional_grf(self) -> dict[str, dict[str, Any]]:
        """GRF per leg on normalised stance time.

        Returns ``{leg: {"s": t / t_LO in [0, 1], "fx", "fy": body weights (None if not given),
        "stance_time": t_LO / sqrt(l0/g) (None for gait-cycle-% curves), "stance_pct": t_LO in %
        of the gait cycle (None for time curves), "axis"}}``.
        """
        return self._nondimensional_curves("grf")

    def nondimensional_power(self) -> dict[str, dict[str, Any]]:
        """Power curves per leg like :meth:`nondimensional_grf`, ``p``/``p_vertical`` in
        m g sqrt(g l0)."""
        return self._nondimensional_curves("power")
