"""Confidence intervals of a fit's parameters and outputs (issue #14): the Gauss-Newton sandwich.

The fit minimises sum_i e_i(theta)^2 over its free quantities theta (the objective of
:mod:`.objective` without its scale), with residual rows

- a spatio-temporal target i: e_i = sqrt(w_i) (y_i(theta) - v_i) / v_i,
- a stance-time term of leg l: e_l = sqrt(w_l) (T_l(theta) - T_l^data) / T_l^data,
- a GRF / power curve c: its node residuals r_c (:meth:`FitObjective.curve_residuals`).

Their Jacobian E = de/dtheta comes from the implicit function theorem on the NLP's active
constraints at the solution (:func:`slipfit.fits.fitting.identifiability.ift_jacobian`, checked
against finite differences of re-solved gaits in tests/test_identifiability_fd.py).  A datum v
with relative standard deviation c perturbs its row by -sqrt(w) dv / v, so, linearised,

    Cov(theta) = H^+ M H^+,   H = E^T E,
    M = sum_(target, stance rows) w_i c_i^2 E_i^T E_i + sum_curves g_c g_c^T,  g_c = E_c^T r_c

(the sandwich: correct whatever the weights, not only for weights 1 / variance).  A curve's
node residuals are correlated along the stance, so a curve enters as one cluster (its score
g_c at the solution, the cluster-robust estimate: model error counted as noise).  The relative
SD c_i of each datum is, in this order: the stated ``noise_pct`` (every target and stance time),
the subject's ``spread`` (stride-to-stride SD from ingest), or one common c estimated from the
target residuals, c^2 = sum r_i^2 / nu with nu = independent data - effective unknowns (a
Student-t quantile with nu degrees of freedom then; none when nu <= 0: the fit says so).
Intervals: theta +- q SE (q: normal or Student-t quantile of the level, default 90 %), on the
log scale (theta exp(+- q SE / theta)) for a quantity positive by definition (k~, angles, d, rho,
the apex speed); outputs by the delta method on the IFT Jacobian of every NLP output; per-leg
parameter ratios (e.g. k.MP / k.LP) by the delta method on the log ratio with the covariance of
the two legs.  A free quantity at
its fit bound is held fixed (its interval is not defined by a linearisation; it is named).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from slipfit.models.outputs import Keying, nlp_outputs
from slipfit.models.params import PARAM_SPECS

from .objective import relative_spread

#: Interval methods of a fit (``uncertainty.method``): the Gauss-Newton sandwich, the sandwich
#: and profile intervals of re-solved fits (:mod:`.profile`, one refit per end and iteration),
#: or none.
UNCERTAINTY_METHODS = ("gauss-newton", "profile", "off")
DEFAULT_LEVEL = 0.90


@dataclass(frozen=True)
class UncertaintyOptions:
    """How a fit computes its intervals (the fit option ``uncertainty``).

    Parameters
    ----------
    method : {"gauss-newton", "profile", "off"}
    level : float
        Two-sided confidence level of the intervals, in (0, 1).
    noise_pct : float or None
        Stated relative SD (%) of every datum (targets, stance times); None: the subject's
        ``spread``, else estimated from the residuals.
    """

    method: str = "gauss-newton"
    level: float = DEFAULT_LEVEL
    noise_pct: float | None = None

    @classmethod
    def from_option(cls, value: Any) -> "UncertaintyOptions":
        """From the fit option: None (defaults), False ("off"), True, or an object of fields."""
        if value is None or value is True:
            return cls()
        if value is False:
            return cls(method="off")
        if not isinstance(value, Mapping):
            raise ValueError(f"uncertainty = {value!r}: give null, true, false or an object "
                             "{method, level, noise_pct}")
        unknown = set(value) - {"method", "level", "noise_pct"}
        if unknown:
            raise ValueError(f"uncertainty: unknown field(s) {sorted(unknown)}; known: "
                             "['method', 'level', 'noise_pct']")
        out = cls(**{**asdict(cls()), **dict(value)})
        if out.method not in UNCERTAINTY_METHODS:
            raise ValueError(f"uncertainty.method = {out.method!r}; choose one of "
                             f"{list(UNCERTAINTY_METHODS)}")
        if isinstance(out.level, bool) or not isinstance(out.level, (int, float)) \
                or not 0 < out.level < 1:
            raise ValueError(f"uncertainty.level = {out.level!r} must be a number in (0, 1)")
        n = out.noise_pct
        if n is not None and (isinstance(n, bool) or not isinstance(n, (int, float))
                              or not math.isfinite(n) or n <= 0):
            raise ValueError(f"uncertainty.noise_pct = {n!r} must be a positive number (%) or null")
        return out

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def output_keys(legs: Sequence[str]) -> list[tuple[str, str | None]]:
    """Every NLP output as (name, leg) keys (per gait: leg None)."""
    keys: list[tuple[str, str | None]] = []
    for spec in nlp_outputs():
        if spec.keying == Keying.GAIT:
            keys.append((spec.name, None))
        else:
            keys.extend((spec.name, leg) for leg in legs)
    return keys


def _relative_sd(subject, name: str, leg: str | None) -> float | None:
    """The subject's relative spread SD / |value| of target ``name`` (the objective's lookup,
    :func:`slipfit.fits.fitting.objective.relative_spread`), None when it gives none."""
    return relative_spread(subject, name, leg)


def _quantile(level: float, nu: float | None) -> float:
    from scipy import stats

    p = 0.5 + level / 2
    return float(stats.norm.ppf(p) if nu is None else stats.t.ppf(p, nu))


def positive(label: str) -> bool:
    """Whether the free quantity ``label`` is positive by definition (its fit bounds are): its
    interval is then taken on the log scale, value * exp(+- q SE / value), never below 0."""
    name = label.partition(".")[0]
    if name == "apex_speed":
        return True
    spec = PARAM_SPECS.get(name)
    return spec is not None and spec.fit_bounds[0] > 0


def _ends(value: float, se: float, q: float, log: bool) -> dict[str, Any]:
    """Interval ends of a value with standard error ``se``: symmetric, or on the log scale."""
    if log and value > 0:
        f = math.exp(q * se / value)
        return {"lower": value / f, "upper": value * f, "scale": "log"}
    return {"lower": value - q * se, "upper": value + q * se, "scale": "linear"}


def gauss_newton(d: Mapping[str, Any], objective, subject, dof: Mapping[str, Any] | None,
                 opts: UncertaintyOptions, at_bound: Sequence[str] = (),
                 objective_value: float | None = None) -> dict[str, Any]:
    """The sandwich covariance and intervals from an :func:`ift_jacobian` record ``d``.

    ``d`` must hold the target rows (``J``, ``y``), the curve rows (``J_curves``, ``r_curves``,
    ``curve_sizes``) and the outputs (``J_outputs``, ``y_outputs``, ``output_keys``; the stance
    times among them); ``objective_value``: the fit's objective there (without its scale; kept
    with (E^T E)^+ for the profile intervals).  Returns the JSON-ready record (see
    :func:`fit_uncertainty`)."""
    labels = list(d["labels"])
    theta = np.asarray(d["theta"], float)
    keep = [i for i, lab in enumerate(labels) if lab not in set(at_bound)]
    out_keys = list(d["output_keys"])
    Jo, yo = np.asarray(d["J_outputs"], float), np.asarray(d["y_outputs"], float)
    rows, resid, names = [], [], []
    # target rows
    for i, (name, leg) in enumerate(objective.target_keys):
        v, w = float(objective.target_values[i]), float(objective.target_weights[i])
        rows.append(math.sqrt(w) * np.asarray(d["J"][i], float) / v)
        resid.append((float(d["y"][i]) - v) / v)
        names.append((name, leg, w))
    for leg in objective.stance_legs:
        j = out_keys.index(("stance_time", leg))
        v, w = objective.stance_values[leg], objective.stance_weights[leg]
        rows.append(math.sqrt(w) * Jo[j] / v)
        resid.append((yo[j] - v) / v)
        names.append(("stance_time", leg, w))
    Et = np.array(rows).reshape(len(rows), len(labels))
    Ec = np.asarray(d["J_curves"], float).reshape(-1, len(labels))
    rc = np.asarray(d["r_curves"], float)
    Et, Ec = Et[:, keep], Ec[:, keep]
    # the relative SD of each datum
    nu = None
    sd = []
    if opts.noise_pct is not None:
        source = f"stated noise {opts.noise_pct:g} % of every datum"
        sd = [opts.noise_pct / 100.0] * len(names)
    else:
        given = [_relative_sd(subject, n, l) for n, l, _ in names]
        n_eff = (dof or {}).get("n_effective_unknowns")
        n_data = (dof or {}).get("n_target_data")
        est = None
        if None in given and names:
            if n_eff is not None and n_data is not None and n_data + len(objective.stance_legs) > n_eff:
                nu = int(n_data + len(objective.stance_legs) - n_eff)
                est = math.sqrt(float(np.sum(np.square(resid))) / nu)
        if all(g is not None for g in given):
            source = "the subject's spread (SD of each datum)"
        elif est is None and names:
            return {"method": "gauss-newton sandwich", "level": opts.level, "available": False,
                    "reason": ("no noise level: the subject gives no spread for "
                               # a stance time is a target and a stance term: named once
                               + ", ".join(dict.fromkeys(f"{n}{'.' + l if l else ''}" for (n, l, _), g
                                                         in zip(names, given) if g is None))
                               + " and the residuals cannot estimate it (independent data "
                                 f"{n_data} + stance terms {len(objective.stance_legs)} <= "
                                 f"{n_eff} effective unknowns); give uncertainty.noise_pct")}
        else:
            source = ("one relative SD estimated from the target residuals "
                      f"({est:.3g}, {nu} degrees of freedom)")
            if any(g is not None for g in given):
                source += " where the subject's spread gives none"
        sd = [g if g is not None else est for g in given]
    w = np.array([n[2] for n in names])
    c = np.array(sd, float)
    H = Et.T @ Et + Ec.T @ Ec
    # a datum of relative SD c perturbs its row (which carries sqrt(w)) by sqrt(w) c
    M = Et.T @ np.diag(w * c * c) @ Et if len(names) else np.zeros_like(H)
    n_curve_clusters = 0
    start = 0
    for size in d["curve_sizes"]:
        g = Ec[start:start + size].T @ rc[start:start + size]
        M = M + np.outer(g, g)
        start += size
        n_curve_clusters += 1
    Hp = np.linalg.pinv(H, rcond=1e-10)
    C = Hp @ M @ Hp
    rank = int(np.linalg.matrix_rank(H, tol=1e-10 * max(1.0, float(np.abs(H).max()))))
    q = _quantile(opts.level, nu)
    kl = [labels[i] for i in keep]
    se = np.sqrt(np.clip(np.diag(C), 0, None))
    params: dict[str, Any] = {}
    for j, lab in enumerate(kl):
        v = float(theta[keep[j]])
        params[lab] = {"value": v, "se": float(se[j]), **_ends(v, float(se[j]), q, positive(lab))}
    for i, lab in enumerate(labels):
        if lab in set(at_bound):
            params[lab] = {"value": float(theta[i]), "se": None, "lower": None, "upper": None,
                           "note": "at its fit bound: held fixed (no linearised interval)"}
    outputs: dict[str, Any] = {}
    Jk = Jo[:, keep]
    for (name, leg), g, y in zip(out_keys, Jk, yo):
        s = float(math.sqrt(max(float(g @ C @ g), 0.0)))
        rec = {"value": float(y), "se": s, "lower": float(y) - q * s, "upper": float(y) + q * s}
        if leg is None:
            outputs[name] = rec
        else:
            outputs.setdefault(name, {})[leg] = rec
    return {"method": "gauss-newton sandwich", "available": True, "level": opts.level,
            "quantile": q, "degrees_of_freedom": nu, "noise": source,
            "relative_sd": {(f"{n}.{l}" if l else n): float(ci) for (n, l, _), ci in zip(names, c)},
            "labels": kl, "covariance": C.tolist(), "rank": rank, "n_params": len(kl),
            "held_at_bounds": [lab for lab in labels if lab in set(at_bound)],
            "n_curve_clusters": n_curve_clusters, "params": params, "outputs": outputs,
            "gn": {"h_inverse": Hp.tolist(), "objective": objective_value},
            "units": "non-dimensional (as params and outputs); SI in params_si / outputs_si"}


def ratios(record: Mapping[str, Any], legs: Sequence[str]) -> dict[str, Any]:
    """Per-leg ratios name.legs[0] / name.legs[1] of every parameter free on both legs, with
    their delta-method interval at the record's level; ``excludes_1`` when it lies wholly on
    one side of 1."""
    if not record.get("available") or len(legs) != 2:
        return {}
    labels, C, q = record["labels"], np.asarray(record["covariance"], float), record["quantile"]
    a, b = legs
    out = {}
    for lab in labels:
        name, _, leg = lab.partition(".")
        other = f"{name}.{b}"
        if leg != a or other not in labels:
            continue
        i, j = labels.index(lab), labels.index(other)
        x, y = record["params"][lab]["value"], record["params"][other]["value"]
        if y == 0 or x == 0:
            continue
        r = x / y
        # delta method on log r (a ratio of positive quantities: an interval that stays > 0)
        var_log = C[i, i] / x**2 + C[j, j] / y**2 - 2 * C[i, j] / (x * y)
        s = math.sqrt(max(var_log, 0.0))
        if r > 0:
            lo, hi = r * math.exp(-q * s), r * math.exp(q * s)
        else:
            lo, hi = r - q * abs(r) * s, r + q * abs(r) * s
        out[f"{name}.{a}/{name}.{b}"] = {"value": r, "se": abs(r) * s, "se_log": s,
                                         "lower": lo, "upper": hi,
                                         "excludes_1": bool(lo > 1 or hi < 1)}
    return out


def to_si(record: Mapping[str, Any], scale, legs: Sequence[str]) -> dict[str, Any]:
    """The record's parameter and output intervals in SI units (linear conversions: the
    parameters' :class:`ParamSpec` ``to_si``, the outputs' unit factor; cadence from the step
    time)."""
    if not record.get("available"):
        return {}
    params = {}
    for lab, rec in record["params"].items():
        name = lab.partition(".")[0]
        if rec.get("se") is None:
            continue
        if name == "apex_speed":
            f, unit = scale.factor("speed"), "m/s"
        else:
            spec = PARAM_SPECS[name]
            f, unit = spec.to_si(1.0, scale) - spec.to_si(0.0, scale), spec.si_unit
        params[lab] = {"unit": unit, **{k: rec[k] * f for k in ("value", "se", "lower", "upper")}}
    outputs: dict[str, Any] = {}
    specs = {s.name: s for s in nlp_outputs()}
    for name, rec in record["outputs"].items():
        f = scale.factor(specs[name].unit_kind)
        if "value" in rec:
            outputs[name] = {k: rec[k] * f for k in ("value", "se", "lower", "upper")}
        else:
            outputs[name] = {leg: {k: r[k] * f for k in ("value", "se", "lower", "upper")}
                             for leg, r in rec.items()}
    st = record["outputs"].get("step_time")
    q = record["quantile"]
    if isinstance(st, dict):
        t = scale.factor("time")
        outputs["cadence"] = {}
        for leg, r in st.items():
            cad = 60.0 / (r["value"] * t)
            s = cad * r["se"] / r["value"]
            outputs["cadence"][leg] = {"value": cad, "se": s, "lower": cad - q * s, "upper": cad + q * s}
    return {"params": params, "outputs": outputs}


def fit_uncertainty(result, objective, free, subject, dof, opts: UncertaintyOptions,
                    eliminate: Sequence[str] = (), at_bound: Sequence[str] = (),
                    objective_value: float | None = None,
                    d: dict[str, Any] | None = None) -> dict[str, Any]:
    """Intervals of a solved fit: the :func:`gauss_newton` record plus ``ratios`` and ``si``.

    ``result``: the best start's GaitResult; ``free``: the fit's FreeVars; ``eliminate``: the
    free quantities the periodicity fixes (outputs here, not parameters); ``d``: its
    :func:`ift_jacobian` record with every output (:func:`output_keys`), if already computed."""
    from .identifiability import ift_jacobian

    legs = list(result.case.config.legs)
    if d is None:
        d = ift_jacobian(result, objective, free, eliminate, outputs=output_keys(legs))
    rec = gauss_newton(d, objective, subject, dof, opts, at_bound, objective_value)
    if rec.get("available"):
        rec["ratios"] = ratios(rec, legs)
        rec["si"] = to_si(rec, subject.scale, legs)
    return rec


def summary_lines(record: Mapping[str, Any] | None) -> list[str]:
    """Lines for a command's summary: each free quantity and per-leg ratio with its interval,
    or why there are none."""
    if not record:
        return []
    if not record.get("available"):
        return [f"intervals: none ({record.get('reason')})"]
    lines = [f"{100 * record['level']:.0f} % intervals ({record['method']}; noise: {record['noise']}):"]
    for lab, rec in record["params"].items():
        if rec.get("se") is None:
            lines.append(f"  {lab}: {rec['value']:.4g} ({rec.get('note')})")
        else:
            lines.append(f"  {lab}: {rec['value']:.4g} [{rec['lower']:.4g}, {rec['upper']:.4g}]")
    for lab, rec in ((record.get("profile") or {}).get("params") or {}).items():
        lo, hi = rec.get("lower"), rec.get("upper")
        lines.append(f"  {lab} (profile): " + (f"[{lo:.4g}, {hi:.4g}]" if lo is not None and hi is not None
                                               else f"not found ({rec.get('note')})"))
    for name, rec in (record.get("ratios") or {}).items():
        lines.append(f"  {name}: {rec['value']:.4g} [{rec['lower']:.4g}, {rec['upper']:.4g}]"
                     + (" (excludes 1)" if rec["excludes_1"] else " (holds 1)"))
    return lines
