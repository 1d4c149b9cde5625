"""The result of a fit (:class:`FitResult`) and the SI units of the fitted parameters.

A :class:`FitResult` holds the best start's solved gait, every start's record, the distinct local
optima and the identifiability of the free quantities; its methods give the parameters in model
and SI units, outputs versus targets, relative errors, the Err_sim summary (thesis sec. 4.3.1),
adjusted R^2 per curve, symmetry ratios, the free quantities stopped by their bounds, and
:meth:`FitResult.to_dict` (the SPEC section 9 RESULT of ``slipfit fit``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from slipfit.models.params import PARAM_SPECS, Params
from slipfit.models.plausibility import CONTRADICTION_WARNINGS, REACH_WARNINGS
from slipfit.models.status import Status

from ..subjects.subject import Subject

from .metrics import (SPATIOTEMPORAL_OUTPUTS, adjusted_r2, err_sim_summary, errors_table,
                      symmetry_ratios)
from .multistart import free_values
from .objective import FitObjective
from .options import FitConfig
from .quality import quality_warnings

def gait_stability(result) -> dict[str, Any]:
    """Largest |eigenvalue| of the apex return map of a solved gait (thesis sec. 3.3;
    :func:`slipfit.models.stability.return_map_eigenvalues`, central differences of the
    event-driven simulator): ``{"spectral_radius", "eigenvalues" (|.|, descending), "stable",
    "coordinates"}``, or the reason it is undefined (a perturbed gait falls within a stride)."""
    from slipfit.models.stability import coordinate_names, return_map_eigenvalues

    config = result.case.config
    try:
        ev = return_map_eigenvalues(config, result.params, result.apex)
    except RuntimeError as exc:  # the gait falls: the message says "return map undefined: ..."
        return {"spectral_radius": None, "eigenvalues": None, "stable": False, "note": str(exc)}
    except ValueError as exc:
        return {"spectral_radius": None, "eigenvalues": None, "stable": False,
                "note": f"return map undefined: {exc}"}
    mags = sorted((float(abs(v)) for v in ev), reverse=True)
    return {"spectral_radius": mags[0], "eigenvalues": mags, "stable": bool(mags[0] < 1.0),
            "coordinates": list(coordinate_names(config))}


def param_si(name: str) -> tuple[str, Any]:
    """``(SI unit, conversion(value, scale))`` of parameter ``name``, from its ParamSpec's unit
    kind and :class:`slipfit.models.units.Scale` (k~ -> N/m, lengths -> m, speeds -> m/s)."""
    spec = PARAM_SPECS[name]
    return spec.si_unit, spec.to_si


#: SI unit and conversion of each parameter registered at import (see :func:`param_si`).
PARAM_SI = {name: param_si(name) for name in PARAM_SPECS}


@dataclass
class FitResult:
    """A fit of one subject (see :func:`fit`)."""

    status: Status
    message: str
    subject: Subject
    config: FitConfig
    best: Any = None                       # GaitResult of the best start
    objective: FitObjective | None = None
    starts: list = field(default_factory=list)
    local_optima: list = field(default_factory=list)
    identifiability: dict | None = None
    wall_s: float = 0.0
    notes: list[str] = field(default_factory=list)
    free_vars: list = field(default_factory=list)
    dof: dict | None = None
    stability: dict | None = None
    plausibility: dict | None = None
    uncertainty: dict | None = None

    @property
    def solved(self) -> bool:
        return self.status == Status.SOLVED

    def at_bounds(self, rel_tol: float = 1e-3) -> list[dict[str, Any]]:
        """Free quantities that ended at one of their fit bounds (the data pull them further)."""
        if self.best is None:
            return []
        values = free_values(self.best, self.free_vars)
        out = []
        for f in self.free_vars:
            if f.name not in PARAM_SPECS:
                continue
            v = values[f.label]
            lo, hi = PARAM_SPECS[f.name].fit_bounds
            span = max(hi - lo, 1e-12)
            for side, b in (("lower", lo), ("upper", hi)):
                if abs(v - b) <= rel_tol * span:
                    out.append({"param": f.label, "value": v, "bound": b, "side": side})
        return out

    def explain_errors(self, threshold_pct: float = 20.0) -> str | None:
        """Why targets miss by more than ``threshold_pct``: the free quantities stopped by their
        bounds and the subject's data flags (see the data README); None if nothing misses."""
        if self.best is None:
            return f"no solution: {self.message}"
        big = [(n, l, e) for n, row in self.errors().items()
               for l, e in (row.items() if isinstance(row, dict) else [(None, row)]) if e > threshold_pct]
        if not big:
            return None
        parts = ["errors above %g %%: " % threshold_pct + ", ".join(
            f"{n}{'.' + l if l else ''} {e:.1f} %" for n, l, e in big)]
        b = self.at_bounds()
        if b:
            parts.append("stopped by fit bounds: " + ", ".join(
                f"{x['param']} = {x['value']:.4g} at its {x['side']} bound" for x in b))
        else:
            parts.append("no free quantity at a bound: a local optimum of the model (the data "
                         "combination is outside what the model reaches nearby)")
        flags = (self.subject.provenance or {}).get("flags") if self.subject.provenance else None
        if flags:
            parts.append("data flags: " + ", ".join(flags))
        data = [w["code"] for w in self.subject.warnings if w["code"] in CONTRADICTION_WARNINGS]
        data += [c for w in (self.subject.provenance or {}).get("warnings") or []
                 if isinstance(w, str) for c in REACH_WARNINGS if w.startswith(f"[{c}]")]
        if data:
            parts.append("the data say why: " + ", ".join(data) + " (input_warnings, "
                         "provenance.warnings; slipfit.models.plausibility)")
        return "; ".join(parts)

    @property
    def gait(self):
        return self.best.gait if self.best is not None else None

    @property
    def params(self) -> Params | None:
        return self.best.params if self.best is not None else None

    def params_si(self) -> dict[str, Any]:
        if self.best is None:
            return {}
        sc = self.subject.scale
        out = {}
        for name in self.best.case.config.used_params:
            unit, conv = param_si(name)
            out[name] = {"unit": unit, **{leg: conv(self.params.get(name, leg), sc)
                                          for leg in self.params.legs}}
        out["apex_speed"] = {"unit": "m/s", "value": self.best.apex.vx * sc.factor("speed")}
        return out

    def outputs(self) -> dict[str, Any]:
        return self.gait.outputs() if self.gait is not None else {}

    def outputs_si(self) -> dict[str, Any]:
        return self.gait.outputs_si(self.subject.scale) if self.gait is not None else {}

    def errors(self, absolute: bool = True) -> dict[str, Any]:
        """Relative errors (%) of every target, SI model outputs vs SI targets."""
        if self.gait is None:
            return {}
        return errors_table(self.outputs_si(), self.subject.targets, absolute=absolute, missing="skip")

    def errors_table(self) -> list[dict[str, Any]]:
        """Rows {output, leg, model, data, error_pct} (signed), SI units."""
        rows = []
        if self.gait is None:
            return rows
        o = self.outputs_si()
        for name, data in self.subject.targets.items():
            items = data.items() if isinstance(data, dict) else [(None, data)]
            for leg, d in items:
                m = o.get(name)
                m = m.get(leg) if isinstance(m, dict) else m
                rows.append({"output": name, "leg": leg, "model": m, "data": d,
                             "error_pct": None if m is None else 100 * (m - d) / d})
        return rows

    def err_sim(self) -> dict[str, Any] | None:
        t = self.errors()
        legs = list(self.subject.legs)
        if not all(n in t and all(l in t[n] for l in legs) for n in SPATIOTEMPORAL_OUTPUTS):
            return None
        s = err_sim_summary({self.subject.id: t}, legs)
        return {"errors": s["per_subject"][self.subject.id], "sum_pct": s["per_subject_sum_pct"][self.subject.id],
                "median_pct": s["median_pct"], "share_below_10": s["share_below"],
                "order": [f"{n}.{l}" for n in SPATIOTEMPORAL_OUTPUTS for l in legs]}

    def r2(self) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        if self.gait is None:
            return out
        for leg, c in self.subject.nondimensional_grf().items():
            g = self.gait.grf(leg)
            t = g["t"].to_numpy()
            row = {}
            for f in ("fy", "fx"):
                if c.get(f) is None:
                    continue
                kw = {}
                if c["stance_time"] is not None:
                    kw = {"t_model": float(t[-1]), "t_data": c["stance_time"]}
                res = adjusted_r2(g[f].to_numpy(), c[f], s_model=t / t[-1], s_data=c["s"], **kw)
                row[f] = res["r2"]
                row[f"{f}_detail"] = res
            out[leg] = row
        return out

    def symmetry(self) -> dict[str, Any] | None:
        names = [n for n in ("step_length", "step_time", "single_support", "double_support")
                 if n in self.subject.targets or (n == "step_time" and "cadence" in self.subject.targets)]
        if self.gait is None or not names:
            return None
        try:
            return symmetry_ratios(self.outputs_si(), self.subject.targets, list(self.subject.legs), names)
        except ValueError:
            return None

    def walking_speed(self) -> dict[str, Any] | None:
        """The walking speed (stride length / stride time) of the fitted gait against the
        subject's (m/s), the apex speed beside it, and how the fit used the datum."""
        sc = self.subject.scale
        data = self.subject.speed_mps or (self.subject.targets or {}).get("speed")
        out: dict[str, Any] = {"mode": self.config.walking_speed, "data_mps": data,
                               "apex_speed_fixed": self.config.apex_speed_fixed}
        if self.gait is not None:
            o = self.outputs()
            out["model_mps"] = o["speed"] * sc.factor("speed")
            out["apex_speed_mps"] = o["apex_speed"] * sc.factor("speed")
            if data:
                out["error_pct"] = 100 * (out["model_mps"] - data) / data
        return out

    def law_errors(self) -> dict[str, Any]:
        """The thesis' law-parameter errors (Tables 4.3-4.6 report the touchdown angle's and the
        COP displacement's): every fitted parameter against the value the subject gives for it
        (``params``: a measured touchdown angle, an ingest's COP regression slope mu), the
        touchdown angles and COP displacements against the subject's targets; signed %."""
        if self.gait is None:
            return {}
        out: dict[str, Any] = {}
        given = self.subject.params or {}
        for f in self.free_vars:
            if f.name == "apex_speed" or f.name not in given:
                continue
            v = given[f.name]
            legs = [f.leg] if f.leg else list(self.params.legs)
            for leg in legs:
                d = v.get(leg) if isinstance(v, dict) else v
                if d is None or not isinstance(d, (int, float)) or d == 0:
                    continue
                m = float(self.params.get(f.name, leg))
                out.setdefault(f.name, {})[leg] = {"model": m, "subject": float(d),
                                                   "error_pct": 100 * (m - d) / d}
        o = self.outputs_si()
        for name in ("theta_td", "cop_displacement"):
            t = (self.subject.targets or {}).get(name)
            if isinstance(t, dict):
                for leg, d in t.items():
                    m = o.get(name, {}).get(leg)
                    if m is not None and d:
                        out.setdefault(name, {})[leg] = {"model": float(m), "subject": float(d),
                                                         "error_pct": 100 * (m - d) / d}
        # a touchdown law whose angle is its parameter (not state-dependent): td_angle IS the
        # touchdown angle, one entry per leg (the measured target's)
        if not self.best.case.config.touchdown_law.state_dependent:
            for leg in list((out.get("td_angle") or {})):
                if leg in (out.get("theta_td") or {}):
                    del out["td_angle"][leg]
        if "td_angle" in out and not out["td_angle"]:
            del out["td_angle"]
        return out

    def dof_summary(self) -> str | None:
        """One line on the fit's degrees of freedom (None without a ``dof`` record): free
        quantities, those the periodicity fixes, independent data, and the warning when the fit
        is not over-determined."""
        d = self.dof
        if not d:
            return None
        fixed = (f"; fixed by periodicity: {', '.join(d['fixed_by_periodicity'])}"
                 if d["fixed_by_periodicity"] else "")
        line = (f"degrees of freedom: {len(d['free'])} free ({', '.join(d['free'])}){fixed}; "
                f"{d['n_effective_unknowns']} effective unknowns for {d['n_data']} independent data "
                f"({d['n_target_data']} targets, {d['n_curve_data']} curve coefficients)")
        return line + (f"; WARNING: {d['warning']}" if d.get("warning") else "")

    def solver_stats(self) -> dict[str, Any]:
        solved = [s for s in self.starts if s.status == Status.SOLVED]
        return {"wall_s": self.wall_s, "n_starts": len(self.starts), "n_solved": len(solved),
                "iterations": int(sum(s.iterations for s in self.starts)),
                "best_start": min(solved, key=lambda s: s.objective).index if solved else None}

    def to_dict(self) -> dict[str, Any]:
        if self.best is not None:
            out = self.best.to_dict()
        else:
            out = {"params": None, "apex": None, "events": [], "outputs": None,
                   "periodicity_residual": None, "solver": {"iterations": 0, "wall_s": self.wall_s}}
        out["status"] = str(self.status)
        out["message"] = self.message
        out.pop("case", None)
        out.pop("nlp", None)
        err = self.errors()
        out.update({
            "subject_id": self.subject.id,
            "subject": self.subject.to_dict(),  # the data fitted (a FIT is self-contained)
            "errors_pct": err,
            "r2": {leg: {k: v for k, v in row.items() if not k.endswith("_detail")}
                   for leg, row in self.r2().items()},
            "identifiability": self.identifiability,
            "starts": [s.to_dict() for s in self.starts],
            "local_optima": self.local_optima,
            "params_si": self.params_si(),
            "outputs_vs_targets": self.errors_table(),
            "err_sim": self.err_sim(),
            "symmetry": self.symmetry(),
            "fit_solver": self.solver_stats(),
            "objective": self.objective.describe() if self.objective else None,
            "fit_objective": min((s.objective for s in self.starts if s.status == Status.SOLVED), default=None),
            "config": self.config.to_dict(),
            "at_bounds": self.at_bounds(),
            "error_explanation": self.explain_errors(),
            "fit_notes": list(self.notes),
            "input_warnings": list(self.subject.warnings),
            "dof": self.dof,
            "walking_speed": self.walking_speed(),
            "law_errors_pct": self.law_errors(),
            "stability": self.stability,
            "plausibility": self.plausibility,
            "uncertainty": self.uncertainty,
        })
        out["quality_warnings"] = quality_warnings(out, self.gait)
        if self.best is not None:
            out["solver"]["wall_s_fit"] = self.wall_s
        return out
