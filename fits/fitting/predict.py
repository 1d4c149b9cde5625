"""Predict a fitted subject's gait at another walking speed (SPEC section 9 ``slipfit predict``).

``predict(fit, walking_speed=V) -> RESULT``: the fitted model and parameters kept (per-leg
stiffness, k_nl, the COP law and its parameters), the periodic gait whose WALKING speed (stride
length / stride time, SPEC sec. 6; never the apex speed) is V m/s, solved by the gait NLP of
:class:`slipfit.ocp.solve.GaitProblem` with the walking speed as an equality constraint and
verified by re-simulation like every solve.

What the speed decides (``prediction["decided_by_speed"]``):

- the apex speed, always (an NLP variable);
- where the periodicity fixes the apex speed (an asymmetric moving-COP gait, or a law that is not
  reversible: :meth:`slipfit.models.laws.CopLaw.vx_independent`), or where the apex speed alone
  does not reach V, the touchdown law's own parameter per leg: ``td_angle`` (``touchdown:
  "angle"``) or ``rho`` (``"vbla"``, only where the periodicity leaves no other freedom: VBLA's
  angle follows the velocity, rho is kept otherwise).  They are free with their fitted values as
  soft targets (the NLP's only objective, relative squared change), so the least change that
  reaches V is chosen.  That optimum is local (several branches of gaits reach V): each
  strategy of :data:`STRATEGIES` (a jump, steps of 10 %) is tried and the least change kept.

The fitted angles are the soft targets' reference (:func:`_touchdown_reference`, the hook for a
future angle-speed law fitted over several speeds).  The solve continues from the fitted gait
(simulated from the fit's apex) to V (steps halved on failure).  V not reached: the closest
solved gait, status not ``"solved"``, the message says the speed reached and why.

RESULT: the SPEC RESULT of the gait (``outputs_si`` with the subject's scale) plus
``prediction`` {walking_speed_mps, from_fit, kept, decided_by_speed, touchdown,
speed_reached_mps, fit_walking_speed_mps, continuation}, and the intervals of
:mod:`slipfit.fits.fitting.propagate` when the fit has an ``uncertainty`` record.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import casadi as ca

from slipfit.models.case import ApexState
from slipfit.models.jsonio import jsonable
from slipfit.models.params import ModelConfig, Params
from slipfit.models.simulate import simulate
from slipfit.models.status import Status
from slipfit.models.units import G, Scale
from slipfit.ocp.solve import GaitProblem, GaitResult

from .options import CONTINUATION_JUMP_IPOPT, CONTINUATION_STEP_IPOPT, FIT_SOLVE_DEFAULTS
from .plausibility import min_single_support_fy

#: Relative tolerance of the walking speed reached (the NLP holds it as an equality to IPOPT's
#: constraint tolerance; this only guards against a solve that returned without it).
SPEED_RTOL = 1e-6
#: Objective scale of the soft targets (relative squared change): O(1) terms for IPOPT.
SOFT_SCALE = 1.0e2
#: Continuation: a failed step is halved; at most this many failed steps in a row.
MAX_HALVINGS = 6
#: Continuation strategies tried for a plan with soft targets (largest step of the walking
#: speed relative to the fit's; None: the whole way first, halved where it fails); the reached
#: gait with the least change is kept.  The gaits reaching a speed with adapted angles are not
#: unique and the least-change objective is a local one: on 2014001_C4_05 (1.42 m/s) steps of
#: 0.05 m/s follow a branch whose angles grow (0.37 rad at 1.85 m/s, squared change 0.087) until
#: a single-support force reaches 0, while the jump lands within 0.01 rad of the fit's angles up
#: to 2.06 m/s; on 2014004_C4_02 jumps to 1.6565 and 1.65646 m/s landed on two optima (angles
#: 0.284/0.287 vs 0.279/0.292 rad, squared change 3e-4 vs 3e-5).
STRATEGIES: tuple[float | None, ...] = (None, 0.1)
MAX_SPEED_STEP: float | None = None
#: Continuation: most solves of one plan.
MAX_SOLVES = 30
#: NLP keep-close weight (the gait NLP's own regularisation of its free quantities): negligible,
#: as in a fit (the soft targets decide among the gaits that reach V).
PREDICT_REGULARISATION = 1e-6
#: IPOPT settings of every prediction solve (over the fit's): optimality to 1e-10, since the
#: least-change optimum lies in a flat valley where the fit's 1e-6 left the per-leg split of the
#: angles wherever the iterations stopped (2014004_C4_02 at 1.6565 vs 1.65646 m/s: angles
#: 0.284/0.287 vs 0.279/0.292 rad, step lengths 0.612/0.637 vs 0.600/0.651 m).
PREDICT_IPOPT: dict[str, Any] = {"tol": 1e-10}
#: Solve options of every prediction (:class:`slipfit.ocp.solve.SolveOptions`): the swing foot
#: held above the ground until its touchdown, and apex ties accepted.  A speed continuation
#: crosses gaits whose single support bounces: without them, predicting 2014007_C4_04 (0.92 m/s)
#: from the fit of its fast trial stalled at 1.16 m/s on NLP gaits the re-simulation refuted (an
#: earlier touchdown; then two equal maxima of y); with them it reaches 0.93 m/s.
PREDICT_CHECKS: dict[str, Any] = {"touchdown_guard": True, "apex_ties": True}
#: The end of the walking gaits: a continuation to a FASTER walk stops at its first failed step
#: once its last accepted gait has a leg whose vertical force in its own single support is below
#: this (body weights).  At 0 the COM leaves the ground (a flight phase: running); the fitted legs walk no
#: faster on this branch, and halving the step again only grinds out solves (on 2014001_C4_05
#: the closest gait to 2.19 m/s walked 1.96 m/s after 96 s of such solves).
WALKING_END_FY_BW = 0.05
#: Key of the walking-speed equality (NLP parameter, m-free non-dimensional speed).
SPEED_KEY = "predict:speed"


def _ref_key(name: str, leg: str) -> str:
    return f"predict:ref:{name}:{leg}"


@dataclass(frozen=True)
class SpeedObjective:
    """Objective hook of a prediction: the walking speed = V (equality), and the soft targets
    ``soft`` ((name, leg) of the parameters the speed decides) at their reference values."""

    soft: tuple[tuple[str, str], ...] = ()

    @property
    def key(self) -> tuple:
        return ("predict-speed-v1", self.soft)

    def hook(self, sym) -> ca.SX:
        B = sym.builder
        v = sym.spatiotemporal()["speed"]
        B.constrain("walking speed = the predicted speed", v - sym.parameter(SPEED_KEY))
        J = ca.SX(0)
        for name, leg in self.soft:
            ref = sym.parameter(_ref_key(name, leg))
            J += ((sym.params[(name, leg)] - ref) / ca.fmax(ca.fabs(ref), 0.05)) ** 2
        return SOFT_SCALE * J

    def values(self, speed: float, reference: Mapping[tuple[str, str], float]) -> dict[str, float]:
        """hook_values for walking speed ``speed`` (non-dimensional) and the references."""
        hv = {SPEED_KEY: float(speed)}
        for key in self.soft:
            hv[_ref_key(*key)] = float(reference[key])
        return hv


# ---------------------------------------------------------------------- input
@dataclass
class FitInput:
    """What a prediction takes from a FIT (dict or FitResult), validated."""

    config: ModelConfig
    params: Params
    apex: ApexState
    scale: Scale
    fit_id: str
    scale_source: str
    solve_options: dict[str, Any]
    uncertainty: dict[str, Any] | None
    fitted_free: list[str] = field(default_factory=list)


def _field(fit: Mapping[str, Any], name: str, kind: type | tuple = dict) -> Any:
    if name not in fit or fit[name] is None:
        raise ValueError(f"fit.{name} is missing: a prediction needs a solved FIT "
                         "(slipfit fit ... --out FIT.json)")
    v = fit[name]
    if not isinstance(v, kind):
        raise ValueError(f"fit.{name} = {v!r} is not {'an object' if kind is dict else kind}")
    return v


def _scale_of(fit: Mapping[str, Any]) -> tuple[Scale, str]:
    """The subject's scale: ``fit["subject"]`` {mass_kg, leg_length_m} (a cohort's stored fit),
    else from the fit's own outputs in both units (l0 = step length SI / non-dim, m from the
    peak vertical force in N over its body weights)."""
    sub = fit.get("subject")
    if isinstance(sub, Mapping) and sub.get("mass_kg") and sub.get("leg_length_m"):
        for key in ("mass_kg", "leg_length_m"):
            v = sub[key]
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"fit.subject.{key} = {v!r} must be a positive number")
        return Scale(float(sub["mass_kg"]), float(sub["leg_length_m"])), "fit.subject"
    o, si = fit.get("outputs"), fit.get("outputs_si")
    if not isinstance(o, Mapping) or not isinstance(si, Mapping):
        raise ValueError("fit.subject (mass_kg, leg_length_m) is missing and fit.outputs / "
                         "fit.outputs_si cannot give the scale")
    try:
        leg = next(iter(o["step_length"]))
        l0 = float(si["step_length"][leg]) / float(o["step_length"][leg])
        m = float(si["peak_fy"][leg]) / (float(o["peak_fy"][leg]) * G)
    except (KeyError, TypeError, ZeroDivisionError, StopIteration):
        raise ValueError("fit.subject (mass_kg, leg_length_m) is missing and fit.outputs_si has "
                         "no step_length / peak_fy to recover it from") from None
    if not (math.isfinite(l0) and l0 > 0 and math.isfinite(m) and m > 0):
        raise ValueError(f"fit.outputs_si gives an invalid scale (leg length {l0!r} m, mass {m!r} kg)")
    return Scale(m, l0), "fit.outputs_si / fit.outputs (step length, peak vertical force)"


def fit_input(fit: Any) -> FitInput:
    """Validate a FIT (``FitResult`` or its ``to_dict()``) for a prediction; ValueError naming
    the field and value."""
    if hasattr(fit, "to_dict") and hasattr(fit, "subject") and hasattr(fit, "best"):
        res = fit
        fit = jsonable(res.to_dict())
        fit["subject"] = {"mass_kg": res.subject.mass_kg, "leg_length_m": res.subject.leg_length_m}
    if not isinstance(fit, Mapping):
        raise ValueError(f"fit must be a FIT object (a dict or FitResult), got {type(fit).__name__}")
    status = fit.get("status")
    if status != str(Status.SOLVED):
        raise ValueError(f"fit.status = {status!r}: a prediction needs a solved fit")
    model = _field(fit, "model")
    try:
        config = ModelConfig.from_dict(model)
        params = Params.from_dict(_field(fit, "params"), config.legs, symmetric=config.symmetric)
        apex = ApexState.from_dict(_field(fit, "apex"), config.legs)
    except ValueError as exc:
        raise ValueError(f"fit: {exc}") from None
    scale, source = _scale_of(fit)
    cfg = fit.get("config") if isinstance(fit.get("config"), Mapping) else {}
    so = dict(cfg.get("solve_options") or FIT_SOLVE_DEFAULTS)
    so["regularisation"] = PREDICT_REGULARISATION
    so["ipopt"] = {**dict(so.get("ipopt") or {}), **PREDICT_IPOPT}
    so.update(PREDICT_CHECKS)
    unc = fit.get("uncertainty") if isinstance(fit.get("uncertainty"), Mapping) else None
    free = [f for f in (fit.get("free") or cfg.get("free") or []) if isinstance(f, str)]
    return FitInput(config, params, apex, scale, str(fit.get("subject_id") or fit.get("id") or "fit"),
                    source, so, unc, free)


def walking_speed_value(v: Any) -> float:
    """A walking speed in m/s: a finite positive number (ValueError naming it otherwise)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"walking_speed = {v!r} must be a number (m/s)")
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"walking_speed = {v!r} m/s must be a finite positive number")
    return float(v)


# ---------------------------------------------------------------------- the law of the angle
def _touchdown_reference(inp: FitInput, speed_mps: float,
                        given: Mapping[str, Any] | None = None) -> dict[tuple[str, str], float]:
    """Reference values of the touchdown law's parameter per leg at ``speed_mps`` (the soft
    targets where the speed decides it): ``given`` {leg: value} where the caller has them (an
    angle-speed law evaluated at the speed, a measured angle), else the fitted values.

    Hook: a fit over several speeds may carry a linear angle-speed law (e.g.
    ``fit["touchdown_law"] = {leg: {"slope", "intercept"}}``); it would be evaluated here at
    ``speed_mps``.  Not implemented: one speed's fit has no slope."""
    name = "td_angle" if inp.config.touchdown == "angle" else "rho"
    legs = inp.config.legs[:1] if inp.config.symmetric else inp.config.legs
    given = dict(given or {})
    for leg, v in given.items():
        if leg not in inp.config.legs:
            raise ValueError(f"touchdown_reference.{leg}: not one of the legs {list(inp.config.legs)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"touchdown_reference.{leg} = {v!r} must be a finite number ({name})")
    return {(name, leg): float(given.get(leg, inp.params.get(name, leg))) for leg in legs}


@dataclass(frozen=True)
class Plan:
    """One way of predicting: the CASE's free list, the soft-target keys, its description."""

    free: tuple[str, ...]
    soft: tuple[tuple[str, str], ...]
    touchdown: str


def plans(inp: FitInput) -> list[Plan]:
    """The ways tried, in order (see the module docstring)."""
    cfg = inp.config
    td_name = "td_angle" if cfg.touchdown == "angle" else "rho"
    legs = cfg.legs[:1] if cfg.symmetric else cfg.legs
    fixed = cfg.cop_law.vx_independent(cfg.symmetric)
    soft = tuple((td_name, leg) for leg in legs)
    free_td = tuple([td_name] if cfg.symmetric else [f"{td_name}.{leg}" for leg in legs])
    adapt = Plan(("apex_speed",) + free_td, soft,
                 (f"{cfg.touchdown}: least change of {td_name} from the fitted "
                  f"{'angles' if td_name == 'td_angle' else 'values'} that reaches the speed"
                  + (" (the periodicity fixes the apex speed of this gait)" if fixed else "")))
    if cfg.touchdown == "vbla":
        if fixed:
            return [adapt]
        return [Plan(("apex_speed",), (), "vbla: rho kept, the angle follows the velocity")]
    if fixed:
        return [adapt]
    return [Plan(("apex_speed",), (), "angle: the fitted touchdown angles kept"), adapt]


# ---------------------------------------------------------------------- solving
@dataclass
class Outcome:
    """A plan's continuation: the last solved gait, the speed it walks, what stopped it."""

    plan: Plan
    problem: GaitProblem
    objective: SpeedObjective
    result: GaitResult | None
    speed: float | None                  # non-dimensional walking speed of ``result``
    reached: bool
    steps: list[dict[str, Any]]
    why: str = ""
    soft_objective: float | None = None  # sum of squared relative changes (reached only)
    strategy: str = ""


def _problem(inp: FitInput, plan: Plan) -> tuple[GaitProblem, SpeedObjective]:
    obj = SpeedObjective(plan.soft)
    case = {"model": inp.config.to_dict(), "params": inp.params.to_dict(),
            "apex_speed": float(inp.apex.vx), "apex": inp.apex.to_dict(), "free": list(plan.free),
            "subject": {"mass_kg": inp.scale.mass_kg, "leg_length_m": inp.scale.leg_length_m}}
    return GaitProblem(case, objective_hook=obj.hook, hook_key=obj.key,
                       options=inp.solve_options), obj


def _speed(result: GaitResult) -> float:
    return float(result.gait.outputs()["speed"])


def solve_at(problem: GaitProblem, objective: SpeedObjective, params: Params, warm: GaitResult,
             speed: float, reference: Mapping[tuple[str, str], float],
             ipopt: Mapping[str, Any] | None = None) -> GaitResult:
    """One warm-started solve of ``problem`` at walking speed ``speed`` (non-dimensional);
    ``ipopt``: this solve's IPOPT caps (default :data:`CONTINUATION_STEP_IPOPT`)."""
    va = float(warm.apex.vx) if warm.apex is not None else float(problem.case.gait_value)
    return problem.solve(params, va, warm=warm, hook_values=objective.values(speed, reference),
                         homotopy=False, ipopt=CONTINUATION_STEP_IPOPT if ipopt is None else ipopt)


def walking_end(result: GaitResult) -> tuple[str, float] | None:
    """(leg, force in BW) of the first leg whose vertical force in its own single support is below
    :data:`WALKING_END_FY_BW` in ``result``'s re-simulated gait, or None."""
    g = result.gait
    if g is None or not g.ok:
        return None
    for leg in g.config.legs:
        try:
            fy = min_single_support_fy(g, leg)
        except RuntimeError:
            continue
        if fy < WALKING_END_FY_BW:
            return leg, fy
    return None


def continue_to(inp: FitInput, plan: Plan, params: Params, gait, v0: float, target: float,
                reference: Mapping[tuple[str, str], float],
                max_step: float | None = MAX_SPEED_STEP) -> Outcome:
    """Continue ``plan``'s gait from the simulated ``gait`` (walking at ``v0``, the fitted
    parameters) to walking speed ``target`` (non-dimensional) and the soft targets'
    ``reference``, both along s in [0, 1] (speed and reference interpolated linearly from the
    fit's): steps of at most ``max_step`` of the fit's walking speed (None: the
    whole way first; the first with
    the IPOPT caps :data:`CONTINUATION_JUMP_IPOPT`, the later :data:`CONTINUATION_STEP_IPOPT`),
    a failed step halved (at most :data:`MAX_HALVINGS` failures in a row, :data:`MAX_SOLVES`
    solves in all; none after a failure once the last accepted gait is at the end of walking,
    :func:`walking_end`), a step that succeeds doubled for the next (up to the largest; a jump
    only until a step has failed)."""
    problem, obj = _problem(inp, plan)
    warm = problem.warm_point(gait, params)
    fitted = {key: float(inp.params.get(*key)) for key in plan.soft}

    def at(s: float) -> tuple[float, dict[tuple[str, str], float]]:
        return v0 + s * (target - v0), {k: fitted[k] + s * (reference[k] - fitted[k]) for k in fitted}

    steps: list[dict[str, Any]] = []
    # the fitted gait itself on this problem's NLP (instant; gives duals and the mesh)
    r = solve_at(problem, obj, params, warm, *at(0.0))
    steps.append({"speed": v0, "s": 0.0, "status": str(r.status), "iterations": r.iterations})
    if not r.solved:
        return Outcome(plan, problem, obj, None, None, False, steps,
                       f"the fitted gait did not solve on the prediction NLP: {r.status}: {r.message}")
    span = abs(target - v0) / max(v0, 1e-9)
    ds_max = min(1.0, max_step / span) if span > 0 and max_step else 1.0
    best, s, ds, fails, failed = r, 0.0, ds_max, 0, False
    while s < 1.0:
        nxt = min(1.0, s + ds)
        v, ref = at(nxt)
        r = solve_at(problem, obj, params, best, v, ref,
                     ipopt=CONTINUATION_JUMP_IPOPT if len(steps) == 1 else None)
        steps.append({"speed": v, "s": nxt, "status": str(r.status), "iterations": r.iterations})
        if r.solved and abs(_speed(r) / v - 1) <= SPEED_RTOL:
            best, s = r, nxt
            ds = min(2 * ds, ds_max) if (not failed or max_step) else ds
            fails = 0
            continue
        fails, failed = fails + 1, True
        why = f"{r.status}: {r.message}" if not r.solved else \
            f"solved at walking speed {_speed(r):.6g} instead of {v:.6g} (non-dimensional)"
        mps = inp.scale.factor("speed")
        end = walking_end(best) if target > _speed(best) else None  # faster: towards running
        if end is not None:
            leg, fy = end
            return Outcome(plan, problem, obj, best, _speed(best), False, steps,
                           f"the walking gaits end: at walking speed {_speed(best) * mps:.4g} m/s "
                           f"the vertical force of leg {leg} in its own single support is down to "
                           f"{fy:.3g} BW (below {WALKING_END_FY_BW:g} BW the COM leaves the "
                           f"ground), and the step to {v * mps:.4g} m/s failed: {why}")
        if fails > MAX_HALVINGS or len(steps) >= MAX_SOLVES:
            return Outcome(plan, problem, obj, best, _speed(best), False, steps,
                           f"the step to walking speed {v * mps:.4g} m/s failed "
                           + (f"({fails} failed steps in a row)" if fails > MAX_HALVINGS
                              else f"({MAX_SOLVES} solves)") + f": {why}")
        ds = (nxt - s) / 2
    out = Outcome(plan, problem, obj, best, _speed(best), True, steps)
    out.soft_objective = float(best.objective) / SOFT_SCALE if best.objective is not None else None
    return out


def predict(fit: Any, walking_speed: float, *, intervals: bool = True,
            fd_step: float | None = None,
            touchdown_reference: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The RESULT of the fitted subject walking at ``walking_speed`` m/s (see the module
    docstring).

    Parameters
    ----------
    fit : dict or FitResult
        A solved fit (``slipfit.fit(...)``, ``FitResult.to_dict()`` or the FitResult).
    walking_speed : float
        Walking speed, m/s (stride length / stride time).
    intervals : bool
        Propagate the fit's ``uncertainty`` record (if it has one) to ``intervals_si``.
    fd_step : float, optional
        Relative finite-difference step of the propagation (default
        :data:`slipfit.fits.fitting.propagate.FD_STEP`).
    touchdown_reference : dict, optional
        {leg: value} of the touchdown law's parameter (``td_angle`` in rad, or ``rho``) the
        soft targets hold where the speed decides it (default: the fitted values); e.g. an
        angle-speed law's value at V.  Changes nothing where the speed decides only the apex
        speed.

    Raises
    ------
    ValueError
        Bad input: a fit that is not solved or lacks a field, a speed that is not a positive
        number (one line naming the field and value).
    """
    t0 = time.perf_counter()
    V = walking_speed_value(walking_speed)
    inp = fit_input(fit)
    factor = inp.scale.factor("speed")
    target = V / factor
    reference = _touchdown_reference(inp, V, touchdown_reference)
    gait = simulate(inp.config, inp.params, inp.apex, 2)
    if not gait.ok:
        raise ValueError(f"fit.apex: the fitted gait does not re-simulate ({gait.status}): "
                         "not a solved fit of this model")
    v0 = float(gait.outputs()["speed"])
    tried: list[Outcome] = []
    for plan in plans(inp):
        cands = []
        for step in (STRATEGIES if plan.soft else (None,)):
            out = continue_to(inp, plan, inp.params, gait, v0, target, reference, max_step=step)
            out.strategy = "jump" if step is None else f"steps of {step:g} x the fit's speed"
            cands.append(out)
        reached = [o for o in cands if o.reached]
        if reached:
            tried.append(min(reached, key=lambda o: o.soft_objective if o.soft_objective is not None
                             else math.inf))
            tried += [o for o in cands if o is not tried[-1]]
            break
        tried += cands
    done = next((o for o in tried if o.reached), None)
    best = done or min((o for o in tried if o.result is not None),
                       key=lambda o: abs(o.speed - target), default=tried[-1])
    res = _result(inp, best, tried, V, v0, target, t0, intervals, fd_step, reference)
    if best.plan.soft:
        res["prediction"]["touchdown_reference"] = {
            "values": {leg: v for (_, leg), v in reference.items()},
            "from": "given (touchdown_reference)" if touchdown_reference else "the fit"}
    return res


def _result(inp: FitInput, out: Outcome, tried: Sequence[Outcome], V: float, v0: float,
            target: float, t0: float, intervals: bool, fd_step: float | None,
            reference: Mapping[tuple[str, str], float]) -> dict[str, Any]:
    from .propagate import propagate

    factor = inp.scale.factor("speed")
    decided = [f for f in out.plan.free]
    kept = [n for n in inp.config.used_params
            if not any(f == n or f.startswith(n + ".") for f in decided)]
    record = {"walking_speed_mps": V, "from_fit": inp.fit_id, "kept": kept,
              "decided_by_speed": decided, "touchdown": out.plan.touchdown,
              "speed_reached_mps": None if out.speed is None else out.speed * factor,
              "fit_walking_speed_mps": v0 * factor, "scale_from": inp.scale_source,
              "tried": [{"decided_by_speed": list(o.plan.free), "touchdown": o.plan.touchdown,
                         "strategy": o.strategy, "reached": o.reached,
                         "squared_change": o.soft_objective, "chosen": o is out, "why": o.why,
                         "continuation": o.steps} for o in tried]}
    if out.result is None:
        msg = (f"no gait predicted at {V:.4g} m/s: " + "; ".join(f"{o.plan.touchdown}: {o.why}"
                                                              for o in tried))
        res: dict[str, Any] = {"status": str(Status.NOT_CONVERGED), "message": msg, "params": None,
                               "apex": None, "events": [], "outputs": None, "outputs_si": None,
                               "periodicity_residual": None,
                               "solver": {"iterations": 0, "wall_s": time.perf_counter() - t0}}
    else:
        res = out.result.to_dict()
        res.pop("case", None)
        res.pop("nlp", None)
        res["solver"]["iterations"] = int(sum(s["iterations"] for o in tried for s in o.steps))
        if out.reached:
            res["status"] = str(Status.SOLVED)
            res["message"] = (f"predicted at walking speed {V:.4g} m/s (fit walked {v0 * factor:.4g} "
                              f"m/s); {out.plan.touchdown}; {out.result.message}")
        else:
            res["status"] = str(Status.NOT_CONVERGED)
            res["message"] = (f"walking speed {V:.4g} m/s not reached: the closest solved gait walks "
                              f"at {out.speed * factor:.4g} m/s (from the fit's {v0 * factor:.4g} "
                              "m/s); " + "; ".join(f"{o.plan.touchdown}: {o.why}" for o in tried))
    res["subject_id"] = inp.fit_id
    res["prediction"] = record
    if out.reached and intervals and inp.uncertainty is not None:
        res.update(propagate(inp, out, target, reference, fd_step=fd_step))
    else:
        why = ("the fit carries no uncertainty record" if inp.uncertainty is None else
               "intervals not asked for" if not intervals else "the speed was not reached")
        res["intervals_si"] = None
        res["intervals"] = {"available": False, "reason": why}
    res["solver"]["wall_s"] = time.perf_counter() - t0
    return jsonable(res)
