"""A fit's options: their names and defaults, and every IPOPT option set of the fit layers.

:func:`resolve_config` turns a subject and the keyword options of
:func:`slipfit.fits.fitting.fit.fit` into a :class:`FitConfig` (what the fit ran with, reported in
its result).  The IPOPT options of every kind of solve a fit makes are set here, and only here:

======================  =================================================================
:data:`FIT_SOLVE_DEFAULTS` ``["ipopt"]``   every solve of a fit (the problem's options; a user's
                        ``solve_options={"ipopt": ...}`` is merged over them)
:data:`CONTINUATION_JUMP_IPOPT`  first continuation step, template -> data (s = 0 -> 1)
:data:`CONTINUATION_STEP_IPOPT`  later continuation steps and their refinements
:data:`CAREFUL_IPOPT`   every solve of the careful continuation
:data:`SEEDED_START_IPOPT`  a start seeded from the best trajectory so far
:data:`OWN_START_IPOPT`  the given start values from their own forward-simulation guess
:func:`timeout_ipopt`   a cohort fit's per-solve wall-time limit (its timeout)
======================  =================================================================

A solve with override ``o`` runs with ``{**problem options' ipopt, **o}`` (the merge of
:meth:`slipfit.ocp.solve.GaitProblem.solve`); :class:`SolveLog` makes each solve of a start and
records that merged dict, so a fit result says what every start actually ran with.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Mapping

from slipfit.models.case import validate_free
from slipfit.models.laws import fit_default_model, walking_box
from slipfit.models.params import ModelConfig
from slipfit.models.schema import validate

from ..subjects.subject import Subject
from .objective import WALKING_SPEED_MODES
from .plausibility import PlausibilityOptions
from .uncertainty import UncertaintyOptions

#: Start region of the quasi-random starts (``start_box="walking"``), non-dimensional: the
#: spring's and every registered law's ``walking_box`` (:func:`slipfit.models.laws.walking_box`,
#: which the fit reads per model).
WALKING_BOX: dict[str, tuple[float, float]] = walking_box()

#: Weight of the NLP's keep-close-to-the-start term in a fit (relative to the fit objective,
#: which is O(1e-3..1) x 1e3): small enough not to bias the fitted values, non-zero so that
#: directions the data do not determine still have a unique optimum.
FIT_REGULARISATION = 1e-6

_OPTION_NAMES = ("model", "free", "params", "apex_speed", "apex_speed_mps", "weights", "targets",
                 "starts", "seed", "start_method", "start_box", "apex_speed_bounds",
                 "solve_options", "warm", "identifiability", "fallback", "walking_speed",
                 "plausibility", "stability", "uncertainty", "progress")
#: The option names (read by the schema generator, slipfit.schemagen).
OPTION_NAMES = _OPTION_NAMES

#: Defaults of a fit of a subject with GRF curves when neither the options nor the subject name a
#: model (real walking, measured on the shared recordings): the tan COP law (its
#: heel-to-toe transition curve) with a Duffing spring k_nl per leg (a spring that stiffens with
#: compression turns omega2's single hump into the double hump of walking), free k, k_nl, d,
#: n_gamma, td_angle per leg and the apex speed; the measured stance times, step lengths, walking
#: speed and touchdown angles as data (those the subject has), stance-time and speed weights 10
#: (the quadratic stance penalty then has the slope of the adjusted R^2's linear time factor at
#: ~5 % error; the speed weight stops a slower gait with a longer stance from buying curve
#: shape).  Measured with 1 start: R^2 >= 0.9 per leg, double hump, stance and speed within 3 %
#: on 5 of the 7 shared trials (today's omega2 defaults: 2 of 7).  Each field applies only where
#: the user gives none; user weights are merged over these.
REAL_WALKING_DEFAULTS: dict[str, Any] = {
    "model": {"cop": "tan"},
    "params": {"d": 0.2, "n_gamma": 3.0},
    "free": ["k", "k_nl", "d", "n_gamma", "td_angle", "apex_speed"],
    "targets": ["stance_time", "step_length", "speed", "theta_td"],
    "weights": {"grf": 1.0, "grf.fx": 0.2, "stance_time": 10.0, "speed": 10.0},
}


def real_walking_defaults(subject: Subject, options: Mapping[str, Any]) -> dict[str, Any] | None:
    """:data:`REAL_WALKING_DEFAULTS` for ``subject`` (targets cut to those it has), or None when
    they do not apply: the subject has no GRF curve, or the options or the subject name a
    model's COP law."""
    named = options.get("model") is not None or bool((subject.model or {}).get("cop"))
    if named or not subject.grf:
        return None
    d = copy.deepcopy(REAL_WALKING_DEFAULTS)
    have = set(subject.targets or {}) | ({"speed"} if subject.speed_mps else set())
    d["targets"] = [t for t in d["targets"] if t in have]
    return d


#: How a fit picks its best solution among the solved starts: ``"report"`` the lowest objective
#: (its return map's largest |eigenvalue| reported), ``"select"`` the most stable of those within
#: :data:`STABILITY_SELECT_RATIO` of the lowest objective, ``"off"`` no return map at all.
STABILITY_MODES = ("report", "select", "off")
STABILITY_SELECT_RATIO = 1.5

#: Solve settings of a fit (overridable by ``solve_options``): a mesh fine enough that the
#: re-simulation check rarely asks for a refinement, and an IPOPT iteration cap so that a start
#: that does not converge fails fast (recorded with its reason; other starts go on).  CPU time of
#: the process, not wall time: the answer must hardly depend on the machine's load (a cohort has
#: its own per-fit wall-clock timeout).  Optimality ``tol`` 1e-6 (the ocp layer's 1e-10 is for
#: gaits; constraint violation stays 1e-10 and every solution is verified by re-simulation): a
#: fit with more free quantities than targets has a flat valley of optima, where IPOPT spent
#: hundreds of iterations for the last digits of stationarity (15 stroke fits, 1 start each:
#: 187 s -> 33 s, the same errors).  MUMPS with the AMD ordering: half the time per iteration of
#: its automatic choice on these KKT systems (measured: 8.5 vs 17 ms at 12 intervals per phase).
FIT_SOLVE_DEFAULTS: dict[str, Any] = {"regularisation": FIT_REGULARISATION, "min_intervals": 12,
                                      "max_refinements": 1,
                                      "ipopt": {"max_iter": 250, "max_cpu_time": 15.0, "tol": 1e-6,
                                                "mumps_pivot_order": 0}}

#: Cold starts of a fit (its template gait, a start from the guess scan) from the gait atlas
#: (:mod:`slipfit.ocp.atlas`)?  No: a fit's path starts where it started before the atlas, so
#: its results do not move (issue #16: "the same results table as before").  Measured with the
#: atlas start: the independent walker's asymmetric omega2 subject stopped at objective 7e-5,
#: k.MP 0.6 % off, where the scan's template leads to 2e-13 and the truth (a fit in a flat
#: valley lands where its start leads; issue #12).  The template is cached per process, so the
#: scan costs one solve per law and speed.
FIT_USE_ATLAS = False
#: ... and the template gait is solved with IPOPT's own MUMPS settings, as before (the ocp
#: layer's default turns MUMPS' permuting scaling off, which moves a fit's path the same way;
#: a fit's own solves run with :data:`FIT_SOLVE_DEFAULTS`, whose IPOPT options replace it).
TEMPLATE_SOLVE_OPTIONS: dict[str, Any] = {"ipopt": {}}

#: IPOPT caps of a continuation step: a warm-started small step converges in a few dozen
#: iterations; one that does not is halved rather than ground out.  The iteration cap is the
#: one that acts (deterministic); the CPU-time cap, 2-3x what the iterations cost at 24
#: intervals per phase, only stops degenerate iterations (two busy processes on 2 cores slow
#: each other's CPU time by up to 1.5x).
CONTINUATION_STEP_IPOPT = {"max_iter": 80, "max_cpu_time": 5.0}
#: ... and of the first step, the whole way from the template to the data (s = 0 -> 1): for
#: most subjects the one solve needed; a larger cap than a step's (measured over the cohort).
CONTINUATION_JUMP_IPOPT = {"max_iter": 200, "max_cpu_time": 10.0}
#: A fast continuation step that IPOPT did not converge is tried once more, from the same point
#: and with the same caps, with the monotone barrier update (Fiacco-McCormick) instead of the
#: adaptive one: where the adaptive update drives the barrier parameter to 1e-9..1e-11 early,
#: the Lagrangian's Hessian needs a regularisation of 1e7..1e8 (IPOPT's lg(rg) 7-8), every
#: iteration refactorises the KKT matrix a dozen times (120-190 ms instead of ~10 ms) and the
#: step ends at its cap or in "Error_In_Step_Computation".  Measured on the leave-one-target-out
#: fit of stroke_02 without its MP double support: the jump ran 98 iterations and 11.8 s of CPU
#: to its cap (every start then failed, 647 s); with the monotone update the same solve
#: converged in 47 iterations, 0.8 s.  Converged steps are never re-solved, so a path that did
#: not fail is the path it was.  (The monotone update for every solve of a fit is no better:
#: over the stroke cohort it lowered 2 fits' objectives and raised 3.)
CONTINUATION_RETRY_IPOPT = {"mu_strategy": "monotone"}

#: IPOPT settings of the careful continuation: the ocp layer's (optimality to 1e-10, MUMPS's
#: automatic ordering) and the fit's iteration cap (:data:`FIT_SOLVE_DEFAULTS`) per solve.
CAREFUL_IPOPT = {"tol": 1e-10, "mumps_pivot_order": 7}

#: IPOPT caps of a start seeded from the best trajectory: an exploration, it fails fast (its
#: record says so) rather than spend the time of the fit.  Iterations and CPU time of the
#: process, not wall time, so that the answer hardly depends on the machine's load (a start
#: whose IPOPT iterations degenerate into inertia corrections can take 0.25 s per iteration;
#: 50 regular ones cost 0.4 s at 12 intervals per phase).
SEEDED_START_IPOPT = {"max_iter": 50, "max_cpu_time": 1.5}

#: IPOPT caps of the given start values solved from their own forward-simulation guess (start 1
#: after a solved template start: :mod:`.multistart`; no homotopy).  A cold start needs more
#: iterations than a seeded one (77 on stroke_06, which it improves: objective 1.57 -> 1.14),
#: but one that does not converge must not cost the fit's 15 s CPU cap and the homotopy
#: (stroke_01 and _05 hit the cap uncapped: the 15-subject cohort took 151 s instead of 111 s).
OWN_START_IPOPT = {"max_iter": 100, "max_cpu_time": 1.5}

#: Slack (s) of IPOPT's per-solve wall-time limit over a cohort fit's whole timeout.
TIMEOUT_WALL_SLACK_S = 0.0


def timeout_ipopt(timeout_s: float) -> dict[str, float]:
    """IPOPT options of a fit with a wall-time budget of ``timeout_s`` s (set by a cohort batch
    when the user gives none: each solve stops at the budget, plus :data:`TIMEOUT_WALL_SLACK_S`)."""
    return {"max_wall_time": float(timeout_s) + TIMEOUT_WALL_SLACK_S}


def ipopt_layers(solve_options: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The merged IPOPT options of each kind of solve of a fit with these (resolved) solve
    options: ``fit`` (a solve without its own caps), ``continuation_jump``,
    ``continuation_step``, ``careful``, ``seeded_start``, ``own_start``."""
    base = dict(solve_options.get("ipopt") or {})
    return {"fit": dict(base), "continuation_jump": {**base, **CONTINUATION_JUMP_IPOPT},
            "continuation_step": {**base, **CONTINUATION_STEP_IPOPT},
            "careful": {**base, **CAREFUL_IPOPT}, "seeded_start": {**base, **SEEDED_START_IPOPT},
            "own_start": {**base, **OWN_START_IPOPT}}


def solve_ipopt(problem: Any, override: Mapping[str, Any] | None) -> dict[str, Any]:
    """The IPOPT options a solve of ``problem`` (a :class:`slipfit.ocp.solve.GaitProblem`) with
    ``ipopt=override`` runs with: the problem's options, then the override."""
    return {**dict(problem.options.ipopt), **dict(override or {})}


class SolveLog:
    """Solves of one start, each recorded with the IPOPT options it ran with.

    ``entries``: ``[{"solve": what, "ipopt": merged options}]`` in order (JSON-ready).
    """

    def __init__(self) -> None:
        self.entries: list[dict[str, Any]] = []

    def _record(self, problem: Any, what: str, ipopt: Mapping[str, Any] | None) -> None:
        self.entries.append({"solve": what, "ipopt": solve_ipopt(problem, ipopt)})

    def solve(self, problem: Any, what: str, *args: Any, ipopt: Mapping[str, Any] | None = None,
              **kwargs: Any) -> Any:
        """``problem.solve(*args, ipopt=ipopt, **kwargs)``, recorded as ``what``."""
        self._record(problem, what, ipopt)
        return problem.solve(*args, ipopt=ipopt, **kwargs)

    def refined(self, problem: Any, what: str, result: Any, gait_value: float, *,
                ipopt: Mapping[str, Any] | None = None, **kwargs: Any) -> Any:
        """``problem.refined(result, gait_value, ipopt=ipopt, **kwargs)``, recorded as ``what``."""
        self._record(problem, what, ipopt)
        return problem.refined(result, gait_value, ipopt=ipopt, **kwargs)


# ---------------------------------------------------------------------- configuration
def _model_dict(subject: Subject, model: Any) -> dict[str, Any]:
    m: dict[str, Any] = {**fit_default_model(), "symmetric": False}
    if subject.model:
        m.update(subject.model)
    if isinstance(model, str):
        m["cop"] = model
    elif isinstance(model, Mapping):
        m.update(model)
    elif model is not None:
        raise ValueError(f"model must be a COP law name or a model object, got {model!r}")
    m["legs"] = list(subject.legs)
    ModelConfig.from_dict(m)  # validates (raises ValueError naming model.<field>)
    return m


def _free_list(free: Any) -> list[str] | None:
    if free is None:
        return None
    if isinstance(free, str):
        free = [f.strip() for f in free.split(",") if f.strip()]
    if not isinstance(free, (list, tuple)) or not all(isinstance(f, str) for f in free):
        raise ValueError(f"free must be a list of names, got {free!r}")
    return list(free)


def _fit_solve_options(user: Mapping[str, Any] | None) -> dict[str, Any]:
    out = copy.deepcopy(FIT_SOLVE_DEFAULTS)
    user = dict(user or {})
    out["ipopt"].update(dict(user.pop("ipopt", None) or {}))
    out.update(user)
    return out


@dataclass
class FitConfig:
    """Everything a fit was run with (reported in the result)."""

    model: dict[str, Any]
    params: dict[str, Any]
    free: list[str]
    apex_speed: float
    weights: dict[str, float]
    targets: list[str] | None
    starts: int
    seed: int
    start_method: str
    start_box: Any
    apex_speed_bounds: tuple[float, float]
    solve_options: dict[str, Any]
    identifiability: bool
    fallback: bool
    walking_speed: str = "target"
    plausibility: PlausibilityOptions = PlausibilityOptions()
    stability: str = "report"
    apex_speed_fixed: bool = False
    defaults: str | None = None  # "real walking": REAL_WALKING_DEFAULTS applied
    uncertainty: UncertaintyOptions = UncertaintyOptions()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy, with ``ipopt_layers``: the merged IPOPT options of each kind of
        solve (:func:`ipopt_layers`)."""
        d = dict(self.__dict__)
        d["plausibility"] = self.plausibility.to_dict()
        d["uncertainty"] = self.uncertainty.to_dict()
        d["apex_speed_bounds"] = list(self.apex_speed_bounds)
        d["ipopt_layers"] = ipopt_layers(self.solve_options)
        return copy.deepcopy(d)


def resolve_config(subject: Subject, options: Mapping[str, Any]) -> FitConfig:
    """The :class:`FitConfig` of a fit of ``subject`` with ``options`` (ValueError naming a bad
    option or value)."""
    validate(options, "fit_options")  # types, shapes, names (slipfit/schemas/fit_options.schema.json)
    unknown = set(options) - set(_OPTION_NAMES)
    if unknown:
        raise ValueError(f"unknown fit option(s) {sorted(unknown)}; known: {list(_OPTION_NAMES)}")
    real = real_walking_defaults(subject, options)
    model = _model_dict(subject, options.get("model") if real is None else real["model"])
    config = ModelConfig.from_dict(model)
    params = copy.deepcopy(real["params"]) if real is not None else {}
    params.update(copy.deepcopy(subject.params or {}))
    params.update(copy.deepcopy(options.get("params") or {}))
    free = _free_list(options.get("free"))
    if free is None:
        free = _free_list(subject.free)
    if free is None and real is not None:
        free = list(real["free"])
    if free is None:
        free = ["k"]
        for name in config.law_params:
            if name not in params:
                free.append(name)
    validate_free(free, config, quantities=("apex_speed",))
    sc = subject.scale
    va = options.get("apex_speed")
    if va is None and options.get("apex_speed_mps") is not None:
        va = float(options["apex_speed_mps"]) / sc.factor("speed")
    # the apex speed is an NLP variable unless the user fixes it (SPEC sec. 9): given a value
    # and not listed in ``free``; the subject's speed_mps is the WALKING speed, data (objective)
    apex_fixed = va is not None and "apex_speed" not in free
    if not apex_fixed and "apex_speed" not in free:
        free = list(free) + ["apex_speed"]
    if va is None:
        va = subject.speed_mps / sc.factor("speed") if subject.speed_mps else 0.35
    if not isinstance(va, (int, float)) or not math.isfinite(va) or va <= 0:
        raise ValueError(f"apex_speed = {va!r} must be a positive number")
    starts = int(options.get("starts", 8))
    if starts < 1:
        raise ValueError(f"starts = {starts} must be >= 1")
    ws = options.get("walking_speed", "target")
    if ws not in WALKING_SPEED_MODES:
        raise ValueError(f"walking_speed = {ws!r}; choose one of {list(WALKING_SPEED_MODES)}")
    if ws == "equality" and not (subject.speed_mps or (subject.targets or {}).get("speed")):
        raise ValueError("walking_speed = 'equality' needs the subject's speed_mps")
    stab = options.get("stability", "report")
    if stab not in STABILITY_MODES:
        raise ValueError(f"stability = {stab!r}; choose one of {list(STABILITY_MODES)}")
    weights = dict(options.get("weights") or {})
    targets = options.get("targets")
    if real is not None:
        weights = {**real["weights"], **weights}
        targets = real["targets"] if targets is None else targets
    return FitConfig(model, params, free, float(va), weights, targets, starts, int(options.get("seed", 0)),
                     options.get("start_method", "sobol"), options.get("start_box", "walking"),
                     tuple(options.get("apex_speed_bounds", (0.6, 1.6))),
                     _fit_solve_options(options.get("solve_options")),
                     bool(options.get("identifiability", True)),
                     bool(options.get("fallback", False)), ws,
                     PlausibilityOptions.from_option(options.get("plausibility")), stab, apex_fixed,
                     "real walking" if real is not None else None,
                     UncertaintyOptions.from_option(options.get("uncertainty")))
