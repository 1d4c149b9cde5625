"""The fit objective: a weighted, smooth mismatch between a gait NLP and a subject's data.

Terms (each dropped where the subject has no data or its weight is 0):

- spatio-temporal: sum_i w_i ((y_i(model) - y_i(data)) / y_i(data))^2 over every target the
  NLP can express symbolically (SPEC sec. 6 names; cadence enters as step_frequency).
- GRF curves (vertical ``fy`` and fore-aft ``fx``, per leg), on normalised stance time
  s = t / t_LO.  The DATA curve is represented by a smooth basis
  ``f(s) = a + b s + sum_m c_m sin(m pi s)`` (least squares, done once in numpy); its
  coefficients are NLP parameters.  The MODEL's GRF at every mesh node and collocation point of
  the stance, at its own (variable) normalised time s_i = (t_i - t_TD) / T_stance, is compared with
  f(s_i); the squared mismatch is integrated by the trapezoid rule over s and divided by the
  data's variance, so the term is (1 - R^2)-like and smooth in every NLP variable.
- stance-time factor (SPEC sec. 7): w ((T_stance(model) - T_stance(data)) / T_stance(data))^2 per
  leg whose curve is on a time axis.
- power (``p`` total = Fx vx + Fy vy, ``p_vertical`` = Fy vy), treated like GRF curves.
- the walking speed (``walking_speed`` of :meth:`FitObjective.from_subject`): the subject's
  ``speed_mps`` (SPEC sec. 9: stride length / stride time, never the apex speed) is a target
  (``"target"``, default; weight ``weights["speed"]``, else the spatio-temporal weight), an
  equality of the NLP's walking speed (``"equality"``, a plausibility term below) or unused
  (``"off"``).
- plausibility (:mod:`.plausibility`): constraints the hook adds to the NLP, their bounds NLP
  parameters like the data.

Every data value and weight is an NLP parameter (``hook_values``), so one built NLP serves
every subject whose data has the same STRUCTURE (:attr:`FitObjective.key`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import casadi as ca
import numpy as np

from slipfit.models.outputs import fitted_outputs

from ..subjects.subject import Subject
from .plausibility import PlausibilityTerms

#: Outputs a fit's objective uses when a subject gives them: the output records the NLP
#: expresses and marks as fitted (:func:`slipfit.models.outputs.fitted_outputs`).
SYMBOLIC_OUTPUTS = tuple(s.name for s in fitted_outputs())

class FitKey(str):
    """Typed key of one fit-objective parameter of the NLP (``GaitSymbols.parameter``) and of its
    value in ``hook_values``: ``term`` ("targets", "target_weights", "stance", "coef", "w"),
    ``leg`` and ``curve`` (e.g. "grf:fy").  It is the string ``fit:<term>[:<leg>[:<curve>]]``,
    so dicts keyed by it read the same as by that string."""

    term: str
    leg: str | None
    curve: str | None

    def __new__(cls, term: str, leg: str | None = None, curve: str | None = None) -> "FitKey":
        text = ":".join(["fit", term] + [p for p in (leg, curve) if p is not None])
        obj = super().__new__(cls, text)
        obj.term, obj.leg, obj.curve = term, leg, curve
        return obj

    @classmethod
    def parse(cls, key: str) -> "FitKey":
        """The key of its string form (ValueError for a string that is not one)."""
        if isinstance(key, FitKey):
            return key
        parts = str(key).split(":", 3)
        if len(parts) < 2 or parts[0] != "fit":
            raise ValueError(f"{key!r} is not a fit-objective key 'fit:<term>[:<leg>[:<curve>]]'")
        return cls(parts[1], *(parts[2:] + [None, None])[:2])


TARGETS = FitKey("targets")
TARGET_WEIGHTS = FitKey("target_weights")


#: How a fit uses the subject's walking speed (see the module docstring).
WALKING_SPEED_MODES = ("target", "equality", "off")

#: Default weights (per term family; a target name overrides its family weight).
DEFAULT_WEIGHTS: dict[str, float] = {"spatiotemporal": 1.0, "grf": 0.5, "stance_time": 1.0,
                                     "power": 0.2}

#: Bounds of the spread factor of a target's weight (see :func:`spread_factors`).
SPREAD_FACTOR_BOUNDS = (0.1, 10.0)


def relative_spread(subject: Subject, name: str, leg: str | None) -> float | None:
    """SD / |value| of target ``name`` (``leg``) from the subject's ``spread``; a step
    frequency's is its cadence's or step time's (to first order); the walking speed's is
    ``spread.speed`` over ``speed_mps``.  None without a positive SD and a non-zero value."""
    spread, targets = subject.spread or {}, subject.targets or {}
    for src in ((name, "cadence", "step_time") if name == "step_frequency" else (name,)):
        sd, val = spread.get(src), targets.get(src)
        if src == "speed" and val is None:
            val = subject.speed_mps
        if isinstance(sd, dict):
            sd, val = sd.get(leg), (val or {}).get(leg) if isinstance(val, dict) else None
        if sd is not None and val and sd > 0:
            return float(sd) / abs(float(val))
    return None


def spread_factors(subject: Subject, keys) -> dict[tuple[str, str | None], float]:
    """Weight factors from the subject's ``spread`` (SD of each target, SI): a target is weighed
    by (cv_ref / cv)^2, cv = SD / |target| its relative spread and cv_ref the median cv of the
    ``keys`` (name, leg) that have one, bounded to :data:`SPREAD_FACTOR_BOUNDS`.  The objective's
    (model - data)/data terms then count like (model - data)/SD: a target that varies little
    across strides or trials weighs more.  Targets without a spread (or SD 0) keep factor 1."""
    cv = {}
    for name, leg in keys:
        c = relative_spread(subject, name, leg)
        if c is not None:
            cv[(name, leg)] = c
    if not cv:
        return {}
    ref = float(np.median(list(cv.values())))
    lo, hi = SPREAD_FACTOR_BOUNDS
    return {k: float(np.clip((ref / c) ** 2, lo, hi)) for k, c in cv.items()}

N_SINE = 10


def _basis(s: np.ndarray | ca.SX, n_sine: int):
    if isinstance(s, np.ndarray):
        cols = [np.ones_like(s), s] + [np.sin(m * math.pi * s) for m in range(1, n_sine + 1)]
        return np.stack(cols, axis=1)
    return [1, s] + [ca.sin(m * math.pi * s) for m in range(1, n_sine + 1)]


def curve_coefficients(s, y, n_sine: int = N_SINE) -> np.ndarray:
    """Least-squares coefficients of the smooth data representation of one curve."""
    s = np.asarray(s, float)
    y = np.asarray(y, float)
    # densify by linear interpolation so sparse curves do not make the fit ill-posed
    sg = np.linspace(0.0, 1.0, max(201, 4 * s.size))
    yg = np.interp(sg, s, y)
    A = _basis(sg, n_sine)
    coef, *_ = np.linalg.lstsq(A, yg, rcond=None)
    return coef


def eval_curve(coef, s, n_sine: int = N_SINE) -> np.ndarray:
    return _basis(np.asarray(s, float), n_sine) @ np.asarray(coef, float)


def stance_series(sym, leg: str) -> tuple[list, list, list, list, list, Any]:
    """(times from TD, Fx, Fy, vx, vy, stance duration) of ``leg``'s stance: symbolic samples at
    every node of the NLP over one whole stance (the COM velocity for power)."""
    plan, cfg = sym.plan, sym.config
    name = sym.stance_of(leg) if not cfg.symmetric else f"{cfg.other(plan.stances[plan.first].leg)}1"
    t_td = sym.event_times[[ph.index for ph in plan.phases
                            if ph.end_event == "TD" and ph.event_stance == name][0]]
    T, FX, FY, VX, VY = [], [], [], [], []

    def add(nd, k, j, shift):
        T.append(nd.t[k] + shift)
        FX.append(nd.grf[k][2 * j])
        FY.append(nd.grf[k][2 * j + 1])
        VX.append(nd.xd[k][2])
        VY.append(nd.xd[k][3])

    for ph, nd in zip(plan.phases, sym.nodes):
        if name not in ph.stances:
            continue
        j = ph.stances.index(name)
        for k in range(len(nd.t)):
            if ph.index > 0 and k == 0:
                continue
            add(nd, k, j, -t_td)
    if name in plan.phases[-1].stances:
        # the stance is still on at the final apex: it continues as the first stance from t = 0
        # (otherwise it lies wholly inside the horizon: the second leg of an asymmetric stride)
        t_end, first = sym.event_times[-1], plan.first
        for ph, nd in zip(plan.phases, sym.nodes):
            if first not in ph.stances or ph.end_event == "APEX":
                continue
            j = ph.stances.index(first)
            for k in range(1, len(nd.t)):
                add(nd, k, j, t_end - t_td)
            if ph.end_event == "LO" and ph.event_stance == first:
                break
    return T, FX, FY, VX, VY, sym.spatiotemporal()["stance_time"][leg]


@dataclass
class FitObjective:
    """Structure and values of one subject's fit objective.

    Build with :meth:`from_subject`; ``hook`` is the ``objective_hook`` of
    :class:`slipfit.ocp.solve.GaitProblem`, ``key`` its cache key, ``hook_values()`` the values.
    """

    target_keys: list[tuple[str, str | None]]
    target_values: np.ndarray
    target_weights: np.ndarray
    curves: list[tuple[str, str]]           # (leg, field) of GRF/power curves
    curve_coef: dict[tuple[str, str], np.ndarray]
    curve_weights: dict[tuple[str, str], float]  # weight / data variance
    stance_legs: list[str]                   # legs with a stance-time term
    stance_values: dict[str, float]
    stance_weights: dict[str, float]
    scale: float = 1.0e3
    n_sine: int = N_SINE
    dropped: list[str] = field(default_factory=list)
    weights: dict[str, float] = field(default_factory=dict)
    spread_factors: dict[str, float] = field(default_factory=dict)  # "name.leg" -> weight factor
    plausibility: PlausibilityTerms | None = None
    walking_speed: str = "target"

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_subject(cls, subject: Subject, weights: Mapping[str, float] | None = None,
                     targets: list[str] | None = None, legs_model: tuple[str, str] | None = None,
                     scale: float = 1.0e3, n_sine: int = N_SINE, walking_speed: str = "target",
                     plausibility: PlausibilityTerms | None = None) -> "FitObjective":
        """Objective of ``subject``: ``weights`` per family (``spatiotemporal``, ``grf``,
        ``stance_time``, ``power``) or per target name / ``grf.fy`` / ``grf.MP.fx`` style keys;
        ``targets`` restricts the spatio-temporal targets used (default: all); ``walking_speed``
        (:data:`WALKING_SPEED_MODES`) says how the subject's walking speed enters (the speed of
        ``"equality"`` is a check of ``plausibility``, which the caller builds); ``plausibility``
        adds its constraints to the NLP."""
        if walking_speed not in WALKING_SPEED_MODES:
            raise ValueError(f"walking_speed = {walking_speed!r}; choose one of {list(WALKING_SPEED_MODES)}")
        w = dict(DEFAULT_WEIGHTS)
        for k, v in (weights or {}).items():
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v < 0:
                raise ValueError(f"weights.{k} = {v!r} must be a finite number >= 0")
            w[k] = float(v)
        nd = subject.nondimensional_targets()
        speed = walking_speed_of(subject)
        if speed is not None:
            nd.pop("speed", None)
            if walking_speed == "target":
                nd["speed"] = speed
        keys, vals, wts, dropped = [], [], [], []
        for name in sorted(nd):
            if targets is not None and name not in targets and not (
                    name == "step_frequency" and "cadence" in targets) and not (
                    name == "speed" and walking_speed == "target"):
                continue
            if name not in SYMBOLIC_OUTPUTS:
                dropped.append(f"target {name}: not expressible in the NLP (reported, not fitted)")
                continue
            wn = w.get(name, w.get("cadence" if name == "step_frequency" else name, w["spatiotemporal"]))
            value = nd[name]
            items = sorted(value.items()) if isinstance(value, dict) else [(None, value)]
            for leg, v in items:
                wl = w.get(f"{name}.{leg}", wn) if leg else wn
                if v == 0:
                    raise ValueError(f"targets.{name}{'.' + leg if leg else ''} = 0: a relative error "
                                     "needs a non-zero target")
                keys.append((name, leg))
                vals.append(float(v))
                wts.append(float(wl))
        # the subject's spread scales the weights the caller did not set by name
        factors = spread_factors(subject, keys)
        user = dict(weights or {})
        for i, (name, leg) in enumerate(keys):
            named = name in user or (leg is not None and f"{name}.{leg}" in user)
            if (name, leg) in factors and not named:
                wts[i] *= factors[(name, leg)]
        curves, coef, cw, st_legs, st_vals, st_w = [], {}, {}, [], {}, {}
        for kind, fields in (("grf", ("fy", "fx")), ("power", ("p", "p_vertical"))):
            data = subject.nondimensional_grf() if kind == "grf" else subject.nondimensional_power()
            for leg in sorted(data):
                c = data[leg]
                for f in fields:
                    if c.get(f) is None:
                        continue
                    wf = w.get(f"{kind}.{leg}.{f}", w.get(f"{kind}.{f}", w[kind]))
                    y = np.asarray(c[f], float)
                    var = float(np.var(np.interp(np.linspace(0, 1, 201), c["s"], y)))
                    if var <= 1e-12:
                        dropped.append(f"{kind}.{leg}.{f}: constant curve (no shape to fit)")
                        continue
                    key = (leg, f"{kind}:{f}")
                    curves.append(key)
                    coef[key] = curve_coefficients(c["s"], y, n_sine)
                    cw[key] = wf / var
                if c.get("stance_time") is not None and leg not in st_legs:
                    st_legs.append(leg)
                    st_vals[leg] = float(c["stance_time"])
                    st_w[leg] = w.get(f"stance_time.{leg}", w["stance_time"])
        obj = cls(keys, np.array(vals), np.array(wts), curves, coef, cw, st_legs, st_vals, st_w,
                  scale, n_sine, dropped, w,
                  {(f"{n}.{l}" if l else n): f for (n, l), f in factors.items()},
                  plausibility, walking_speed)
        total = float(np.sum(obj.target_weights)) + sum(cw.values()) + sum(st_w.values())
        if walking_speed == "equality" and speed is None:
            raise ValueError("walking_speed = 'equality' needs the subject's speed_mps")
        if not keys and not curves:
            raise ValueError("targets: the subject has no target and no curve the fit can use")
        if total <= 0:
            raise ValueError(f"weights: every objective weight is zero ({w})")
        return obj

    # ------------------------------------------------------------------ NLP side
    @property
    def key(self) -> tuple:
        """Structure of the objective (hashable): same key -> same NLP."""
        return ("fit-objective-v2", tuple(self.target_keys), tuple(self.curves),
                tuple(self.stance_legs), self.scale, self.n_sine,
                self.plausibility.key if self.plausibility is not None else None)

    def hook(self, sym) -> ca.SX:
        out = sym.spatiotemporal()
        J = ca.SX(0)
        n = len(self.target_keys)
        if n:
            tv = sym.parameter(TARGETS, n)
            tw = sym.parameter(TARGET_WEIGHTS, n)
            for i, (name, leg) in enumerate(self.target_keys):
                m = out[name][leg] if leg is not None else out[name]
                J += tw[i] * ((m - tv[i]) / tv[i]) ** 2
        for _, s, diff, wpar in self._curve_mismatch(sym):
            err = [d**2 for d in diff]
            integral = 0
            for i in range(len(s) - 1):
                integral += 0.5 * (s[i + 1] - s[i]) * (err[i] + err[i + 1])
            J += wpar * integral
        for leg in self.stance_legs:
            Ts = out["stance_time"][leg]
            tpar = sym.parameter(FitKey("stance", leg), 2)  # (value, weight)
            J += tpar[1] * ((Ts - tpar[0]) / tpar[0]) ** 2
        if self.plausibility is not None:
            self.plausibility.hook(sym)
        return self.scale * J

    def _curve_mismatch(self, sym):
        """For every curve: ``(key, s, model - data at s, weight)`` at the model's stance nodes,
        s = t / t_stance (data as the smooth basis whose coefficients are NLP parameters)."""
        series = {}
        for leg, kf in self.curves:
            if leg not in series:
                series[leg] = stance_series(sym, leg)
            T, FX, FY, VX, VY, Ts = series[leg]
            kind, f = kf.split(":")
            if kind == "grf":
                model = FX if f == "fx" else FY
            else:
                model = [fx * vx + fy * vy for fx, fy, vx, vy in zip(FX, FY, VX, VY)] if f == "p" \
                    else [fy * vy for fy, vy in zip(FY, VY)]
            cpar = sym.parameter(FitKey("coef", leg, kf), self.n_sine + 2)
            wpar = sym.parameter(FitKey("w", leg, kf), 1)
            s = [t / Ts for t in T]
            diff = []
            for si, mi in zip(s, model):
                b = _basis(si, self.n_sine)
                diff.append(mi - sum(b[q] * cpar[q] for q in range(self.n_sine + 2)))
            yield (leg, kf), s, diff, wpar

    def curve_residuals(self, sym) -> list:
        """Residuals r_i = sqrt(w trapezoid_i / var) (F_model(s_i) - f_data(s_i)) of every curve
        (their squares sum to the curve terms of the objective, up to the trapezoid rule)."""
        res = []
        for _, s, diff, wpar in self._curve_mismatch(sym):
            res.extend(self.residual_rows(s, diff, wpar))
        return res

    @staticmethod
    def residual_rows(s: list, diff: list, wpar: Any) -> list:
        """The residual rows of one curve (see :meth:`curve_residuals`)."""
        n = len(s)
        rows = []
        for i, d in enumerate(diff):
            lo, hi = s[max(i - 1, 0)], s[min(i + 1, n - 1)]
            rows.append(ca.sqrt(wpar * ca.fmax(0.5 * (hi - lo), 1e-12)) * d)
        return rows

    def hook_values(self) -> dict[str, Any]:
        hv: dict[str, Any] = {}
        if self.target_keys:
            hv[TARGETS] = self.target_values
            hv[TARGET_WEIGHTS] = self.target_weights
        for key in self.curves:
            leg, kf = key
            hv[FitKey("coef", leg, kf)] = self.curve_coef[key]
            hv[FitKey("w", leg, kf)] = self.curve_weights[key]
        for leg in self.stance_legs:
            hv[FitKey("stance", leg)] = [self.stance_values[leg], self.stance_weights[leg]]
        if self.plausibility is not None:
            hv.update(self.plausibility.hook_values())
        return hv

    def value(self, model_outputs: Mapping[str, Any], gait=None) -> float:
        """The objective evaluated on a (re-simulated) gait's outputs, without the scale."""
        J = 0.0
        for (name, leg), v, wt in zip(self.target_keys, self.target_values, self.target_weights):
            m = model_outputs[name][leg] if leg is not None else model_outputs[name]
            J += wt * ((m - v) / v) ** 2
        return J

    def describe(self) -> dict[str, Any]:
        return {"targets": [f"{n}.{l}" if l else n for n, l in self.target_keys],
                "target_weights": [float(v) for v in self.target_weights],
                "curves": [f"{kf.replace(':', '.')}.{leg}" for leg, kf in self.curves],
                "curve_representation": f"a + b s + sum_{{m=1..{self.n_sine}}} c_m sin(m pi s), "
                                        "s = t / t_LO; model nodes compared at their own s, "
                                        "trapezoid-integrated, divided by the data variance",
                "stance_time_terms": list(self.stance_legs), "weights": dict(self.weights),
                "scale": self.scale, "dropped": list(self.dropped),
                "spread_factors": dict(self.spread_factors), "walking_speed": self.walking_speed,
                "constraints": [{"name": c.key, "label": c.label, "lower": c.lower, "upper": c.upper,
                                 "unit": c.unit} for c in (self.plausibility.checks if self.plausibility else [])]}


def walking_speed_of(subject: Subject) -> float | None:
    """The subject's walking speed, non-dimensional: its ``speed_mps`` (SPEC sec. 9), else its
    ``speed`` target; None when it has neither."""
    sc = subject.scale
    v = (subject.targets or {}).get("speed")
    if subject.speed_mps:
        if v and abs(float(v) / float(subject.speed_mps) - 1) > 1e-6:
            raise ValueError(f"speed_mps = {subject.speed_mps!r} and targets.speed = {v!r} disagree "
                             "(both are the walking speed, m/s): give one")
        return float(subject.speed_mps) / sc.factor("speed")
    return float(v) / sc.factor("speed") if v else None
