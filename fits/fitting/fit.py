"""Fit a SLIP-COP walking model to one subject (SPEC section 9 ``slipfit fit``).

``fit(subject, **options) -> FitResult``; ``fit_dict(subject_dict, **options) -> dict`` (the SPEC
RESULT plus errors_pct, r2, identifiability, starts, local_optima, ...); the command
``slipfit fit SUBJECT.json --out FIT.json`` is :mod:`slipfit.commands.fit`.  Option names,
defaults and the IPOPT settings: :mod:`slipfit.fits.fitting.options`; the result:
:mod:`slipfit.fits.fitting.result`.

Options (keyword arguments; they override the subject file's ``model``/``params``/``free``):

model : str or dict
    COP law name (``"omega2"``) or a CASE ``model`` dict.  Default: omega2, angle touchdown,
    asymmetric, the subject's legs.
free : list of str or "a,b"
    Free quantities by name (``k`` both legs, ``k.MP``, ``td_angle.LP``, ``rho``, ``d``,
    ``n_gamma``, ``mu.MP``, ``u_td.LP``, ``apex_speed``).  Default: ``k`` and ``apex_speed``,
    plus the COP/touchdown law's parameters the subject does not give (mu, d, u_td, rho) and
    ``td_angle`` when not measured.
params : dict
    Fixed values and start values (non-dimensional, CASE style).
apex_speed : float
    Start (or fixed) apex speed, non-dimensional; ``apex_speed_mps`` in m/s.  Default: the
    subject's walking speed, else 0.35.
weights : dict
    Objective weights (see :mod:`slipfit.fits.fitting.objective`).
targets : list of str
    Restrict the spatio-temporal targets used in the objective (all are still reported).
starts, seed, start_method : int, int, str
    Multistart size, seed and sequence (``sobol``/``halton``).
start_box : "walking", "bounds" or float
    Where the quasi-random starts are drawn: ``"walking"`` (default) the thesis' fit bounds
    intersected with the laws' walking box (:func:`slipfit.models.laws.walking_box`: the region where walking gaits of the model exist on
    the fit's mesh: a start at k~ = 700 on a mesh made for k~ = 20 costs IPOPT its whole time
    budget), ``"bounds"`` the full fit bounds, or a factor f around the start values (k~: x/÷ f,
    others: +- (f - 1) x start), clipped to the bounds.  The NLP's bounds are always the fit
    bounds.
apex_speed_bounds : (lo, hi)
    Relative bounds of the sampled apex speed (default 0.6, 1.6 x start).
solve_options : dict
    :class:`slipfit.ocp.solve.SolveOptions` fields (e.g. ``n_intervals`` to share one NLP over a
    cohort).
warm : FitResult
    A previous fit of the same structure whose trajectory seeds the first start.
identifiability : bool
    Compute the identifiability of the free parameters (default True).
progress : callable
    Called with each start's record as it finishes (e.g. a progress bar); not part of the
    fit's configuration.
walking_speed : "target", "equality" or "off"
    How the subject's walking speed (``speed_mps``: stride length / stride time, SPEC sec. 6/9,
    never the apex speed) enters: a target (default; weight ``weights["speed"]``), an equality
    constraint of the NLP's walking speed, or unused.  The apex speed is an NLP variable unless
    the user fixes it (``apex_speed`` given and not in ``free``).
plausibility : None, bool or dict
    The plausibility checks (:mod:`slipfit.fits.fitting.plausibility`): reported with margins on
    every fit (None, default), also NLP constraints (True or ``{"constrain": true, ...}``), or
    none (False).
stability : "report", "select" or "off"
    The apex return map's largest |eigenvalue| of the best gait (default ``"report"``).
uncertainty : None, bool or dict
    Confidence intervals of the free quantities, the outputs and the per-leg parameter ratios
    (:mod:`slipfit.fits.fitting.uncertainty`): ``{"method": "gauss-newton" | "profile" | "off",
    "level": 0.9, "noise_pct": None}``; None/True the defaults, False none.  In the result's
    ``uncertainty`` ("profile": also the profile intervals of re-solved fits,
    :mod:`slipfit.fits.fitting.profile`, in ``uncertainty.profile``).

A subject with GRF curves and no named model gets the real-walking defaults
(:data:`slipfit.fits.fitting.options.REAL_WALKING_DEFAULTS`).  Every result carries ``dof``
(free quantities, those the periodicity fixes, independent data, a warning when the fit is not
over-determined, :mod:`slipfit.fits.fitting.dof`).
"""
from __future__ import annotations

import time
from typing import Any, Mapping

from slipfit.models.jsonio import jsonable
from slipfit.models.laws import walking_box
from slipfit.models.params import PARAM_SPECS, ModelConfig, Params
from slipfit.ocp.solve import GaitProblem
from slipfit.models.status import Status, closest_to_solved

from ..subjects.subject import Subject

from .dof import degrees_of_freedom, fixed_by_periodicity
from .identifiability import identifiability_of, ift_jacobian
from .multistart import LOG_UNIFORM, FreeVar, distinct_optima, run_multistart
from .objective import FitObjective, walking_speed_of
from .options import STABILITY_SELECT_RATIO, FitConfig, resolve_config
from .plausibility import PlausibilityTerms
from .result import FitResult, gait_stability
from .uncertainty import fit_uncertainty, output_keys


def _free_vars(cfg: FitConfig, config: ModelConfig, params: Params) -> list[FreeVar]:
    out = []
    legs = config.legs[:1] if config.symmetric else config.legs
    box = walking_box(config)
    for item in cfg.free:
        if item == "apex_speed":
            lo, hi = cfg.apex_speed_bounds
            out.append(FreeVar("apex_speed", "apex_speed", None, max(1e-2, lo * cfg.apex_speed),
                               min(5.0, hi * cfg.apex_speed), False, cfg.apex_speed))
            continue
        name, _, leg = item.partition(".")
        for lg in ([leg] if leg else legs):
            lo, hi = PARAM_SPECS[name].fit_bounds
            start = params.get(name, lg)
            start = min(max(start, lo), hi)
            log = name in LOG_UNIFORM or (lo > 0 and hi / lo > 20)
            if cfg.start_box == "walking":
                wlo, whi = box.get(name, (lo, hi))
                lo, hi = max(lo, wlo), min(hi, whi)
            elif cfg.start_box != "bounds":
                f = float(cfg.start_box)
                if log:
                    lo, hi = max(lo, start / f), min(hi, start * f)
                else:
                    span = (f - 1) * max(abs(start), 0.05)
                    lo, hi = max(lo, start - span), min(hi, start + span)
            label = name if config.symmetric else f"{name}.{lg}"
            if any(v.label == label for v in out):
                continue
            out.append(FreeVar(label, name, None if config.symmetric else lg, lo, hi, log, start))
    return out


def fit(subject: Mapping[str, Any] | Subject, **options: Any) -> FitResult:
    """Fit the model to ``subject`` (see the module docstring for the options)."""
    t0 = time.perf_counter()
    subj = subject if isinstance(subject, Subject) else Subject.from_dict(subject)
    cfg = resolve_config(subj, options)
    config = ModelConfig.from_dict(cfg.model)
    params = Params.from_dict(cfg.params, config.legs, symmetric=config.symmetric)
    free = _free_vars(cfg, config, params)
    plaus = PlausibilityTerms.build(
        cfg.plausibility, config, config.legs, leg_length_m=subj.leg_length_m,
        free={(f.name, f.leg or config.legs[0]) for f in free if f.name != "apex_speed"},
        measured_td=(subj.targets or {}).get("theta_td") or (subj.params or {}).get("td_angle"),
        walking_speed=walking_speed_of(subj) if cfg.walking_speed == "equality" else None)
    objective = FitObjective.from_subject(subj, cfg.weights, cfg.targets,
                                          walking_speed=cfg.walking_speed, plausibility=plaus)
    # clip start values into the bounds (a measured value may sit outside)
    upd = {}
    for f in free:
        if f.name != "apex_speed":
            for leg in ([f.leg] if f.leg else config.legs):
                upd.setdefault(f.name, {})[leg] = f.start
    params = params.replace(upd)
    case = {"model": cfg.model, "params": params.to_dict(), "apex_speed": cfg.apex_speed,
            "free": list(cfg.free),
            "subject": {"mass_kg": subj.mass_kg, "leg_length_m": subj.leg_length_m}}
    problem = GaitProblem(case, objective_hook=objective.hook, hook_key=objective.key,
                          options=cfg.solve_options)
    warm = options.get("warm")
    base = None
    if warm is not None and getattr(warm, "best", None) is not None and warm.objective is not None \
            and warm.objective.key == objective.key and warm.best.nlp is not None \
            and tuple(warm.best.case.free) == tuple(problem.case.free) \
            and warm.best.case.config == problem.case.config:
        base = warm.best
    records = run_multistart(problem, objective, free, params, n_starts=cfg.starts, seed=cfg.seed,
                             method=cfg.start_method, base=base, fallback=cfg.fallback,
                             gait_default=cfg.apex_speed, progress=options.get("progress"))
    notes = list(objective.dropped)
    if base is not None and not any(r.status == Status.SOLVED for r in records):
        # a warm start is a speed-up, never a different answer: without one solved start the
        # fit starts again as a cold one (the template gait continued to the data)
        notes.append("the warm start solved no start (" + "; ".join(
            f"start {r.index}: {r.reason}" for r in records) + "): fitted cold from the template gait")
        records = run_multistart(problem, objective, free, params, n_starts=cfg.starts,
                                 seed=cfg.seed, method=cfg.start_method, base=None,
                                 fallback=cfg.fallback, gait_default=cfg.apex_speed,
                                 progress=options.get("progress"))
    solved = [r for r in records if r.status == Status.SOLVED]
    dof = degrees_of_freedom(config, [f.label for f in free], cfg.free, objective)
    if dof["warning"]:
        notes.append(dof["warning"])
    if not solved:
        msg = "every start failed: " + "; ".join(f"start {r.index}: {r.reason}" for r in records)
        status = closest_to_solved(r.solver_status for r in records)  # a SPEC status
        res = FitResult(status, msg, subj, cfg, None, objective, records, [], None,
                        time.perf_counter() - t0, notes, free)
        res.dof = dof
        return res
    best, stability, why = _select(solved, cfg.stability)
    optima = distinct_optima(records, free)
    res = FitResult(Status.SOLVED, f"best of {len(solved)}/{len(records)} solved starts (start "
                    f"{best.index}, objective {best.objective:.4g}{why}); {best.reason}", subj, cfg,
                    best.result, objective, records, optima, None, 0.0, notes, free)
    res.dof = dof
    res.stability = stability
    if plaus.checks:
        res.plausibility = plaus.margins(best.result.gait, best.result.params)
        if not res.plausibility["inside"]:
            notes.append("the re-simulated gait is outside the plausibility bounds: "
                         + ", ".join(res.plausibility["violated"]))
    eliminated = fixed_by_periodicity(config, cfg.free)
    ift = None  # one implicit-function solve serves the identifiability and the intervals
    if cfg.identifiability or cfg.uncertainty.method != "off":
        try:
            ift = ift_jacobian(best.result, objective, free, eliminated,
                               outputs=output_keys(list(config.legs)))
        except Exception as exc:  # pragma: no cover - diagnostics must not sink a fit
            why = f"implicit-function Jacobian failed: {exc}"
            res.identifiability = {"warning": why, "params": {}} if cfg.identifiability else None
            if cfg.uncertainty.method != "off":
                res.uncertainty = {"available": False, "reason": why}
    if cfg.identifiability and ift is not None:
        try:
            res.identifiability = identifiability_of(best.result, objective, free,
                                                     eliminate=eliminated, d=ift)
            if res.identifiability.get("warning"):
                notes.append(res.identifiability["warning"])
        except Exception as exc:  # pragma: no cover - diagnostics must not sink a fit
            res.identifiability = {"warning": f"identifiability failed: {exc}", "params": {}}
    if cfg.uncertainty.method != "off" and ift is not None:
        try:
            res.uncertainty = fit_uncertainty(
                best.result, objective, free, subj, dof, cfg.uncertainty, eliminate=eliminated,
                at_bound=[b["param"] for b in res.at_bounds()], objective_value=best.objective,
                d=ift)
            if not res.uncertainty.get("available"):
                notes.append("intervals: " + res.uncertainty["reason"])
            elif cfg.uncertainty.method == "profile":
                from .profile import profile_intervals

                res.uncertainty["profile"] = profile_intervals(res)
        except Exception as exc:  # pragma: no cover - diagnostics must not sink a fit
            res.uncertainty = {"available": False, "reason": f"intervals failed: {exc}"}
    res.wall_s = time.perf_counter() - t0
    return res


def _select(solved: list, mode: str) -> tuple[Any, dict | None, str]:
    """The best start, its stability record (None with ``mode="off"``) and a note.

    ``"report"``: the lowest objective.  ``"select"``: among the distinct solutions within
    :data:`~slipfit.fits.fitting.options.STABILITY_SELECT_RATIO` of the lowest objective, the one
    with the smallest largest |eigenvalue| of the apex return map (a stable one if any)."""
    best = min(solved, key=lambda r: r.objective)
    if mode == "off":
        return best, None, ""
    if mode == "report":
        return best, gait_stability(best.result), ""
    near = [r for r in solved if r.objective <= STABILITY_SELECT_RATIO * best.objective + 1e-12]
    scored = [(r, gait_stability(r.result)) for r in near]
    ok = [(r, st) for r, st in scored if st.get("spectral_radius") is not None]
    if not ok:
        return best, scored[0][1] if scored else gait_stability(best.result), ""
    r, st = min(ok, key=lambda t: (t[1]["spectral_radius"], t[0].objective))
    why = "" if r is best else (f"; the most stable of {len(near)} within "
                                f"{STABILITY_SELECT_RATIO}x the lowest objective {best.objective:.4g}")
    return r, st, why


def fit_dict(subject: Mapping[str, Any], **options: Any) -> dict[str, Any]:
    """:func:`fit` on a subject dict, returning the JSON-ready dict (``to_dict()``)."""
    return jsonable(fit(subject, **options).to_dict())
