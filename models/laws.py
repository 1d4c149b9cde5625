"""One record per COP law and per touchdown law (SPEC sections 4, 5): every layer reads these.

A COP law says where a stance leg's centre of pressure p is; a touchdown law says at which leg
angle a swing leg lands.  Each is a small frozen dataclass (:class:`CopLaw`,
:class:`TouchdownLaw`) with its parameters (their :class:`~slipfit.models.paramspec.ParamSpec`),
its equations as CasADi callables, and the values and hints the solver and the fitting layer need
(easy values for homotopy, template values of a fit's first gait, the region of a fit's starts,
plausible parameter ranges).  The registries :data:`COP_LAWS` and :data:`TOUCHDOWN_LAWS` map names
to records; :func:`register_cop_law` and :func:`register_touchdown_law` add a user's law.

Kinds of COP law (:class:`LawKind`)
-----------------------------------
- ``fixed``: p is a function of the stance constants (the pivot stays at the heel).
- ``differential``: the law has its own per-stance states (``states``, named like
  :class:`~slipfit.models.case.ApexState` fields) with right-hand sides ``state_rhs``; p and
  dp/dt are functions of them.  Initial values at touchdown: ``touchdown_states``.
- ``algebraic``: p is the root of ``residual(stance) = 0`` (a DAE, one algebraic variable per
  stance leg; SPEC sec. 4: never the twice-differentiated ODE); ``progress(theta, const)`` is
  the explicit inverse s = p - p(TD) at a leg angle (the start of a simulation), and dp/dt
  follows from the implicit function theorem.

Stance constants
----------------
Every stance leg has constants fixed during its stance: :data:`STANCE_COMMON` (COP and angle at
touchdown, leg spring) followed by the law's ``stance_params`` and the constants of its data
field, if any (:meth:`CopLaw.stance_constant_names`).  The phase models, the simulator and the
NLP all build the vector with :func:`stance_constants`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from .paramspec import (INF, PARAM_SPECS, SPRING_PARAMS, SPRING_TEMPLATE, SPRING_WALKING_BOX,
                        ParamSpec, register_param)

#: Stance constants every law has: COP at touchdown, touchdown angle of this stance, leg spring.
STANCE_COMMON: tuple[str, ...] = ("p_td", "theta_td") + tuple(s.name for s in SPRING_PARAMS)

#: Names a differential law's states may have: the apex state's COP fields (SPEC section 9).
STATE_NAMES: tuple[str, ...] = ("cop_progress", "cop_speed")

#: Default foot length of the plausibility constraints, per leg length (about 0.26 m of a 0.9 m
#: leg: a human foot is ~15 % of body height, the leg ~53 %).
FOOT_LENGTH = 0.3


class LawKind(StrEnum):
    """How a COP law determines the COP (see the module docstring)."""

    FIXED = "fixed"
    DIFFERENTIAL = "differential"
    ALGEBRAIC = "algebraic"


# ---------------------------------------------------------------------------------------------
# Geometry of one stance leg (the vocabulary of SPEC section 2)
# ---------------------------------------------------------------------------------------------

def leg_geometry(x, y, p):
    """Leg vector from COP to COM: returns ``(dx, l, theta)`` with theta = atan2(x - p, y)."""
    dx = x - p
    l = ca.sqrt(dx**2 + y**2)
    return dx, l, ca.atan2(dx, y)


@dataclass(frozen=True)
class Stance:
    """Symbols (or numbers) of one stance leg at one instant.

    Attributes
    ----------
    x, y, vx, vy : COM state.
    p : the leg's COP (for an algebraic law: its algebraic variable).
    const : stance constants by name (:meth:`CopLaw.stance_constant_names`).
    states : the law's own states by name (differential laws).
    cop_speed : dp/dt where known (for plausibility conditions).
    l : the leg length where already computed (else from x, y, p).
    """

    x: Any
    y: Any
    vx: Any
    vy: Any
    p: Any
    const: Mapping[str, Any]
    states: Mapping[str, Any] = field(default_factory=dict)
    cop_speed: Any = None
    l: Any = None

    @property
    def dx(self):
        """x - p."""
        return self.x - self.p

    @property
    def length(self):
        """Leg length l = hypot(x - p, y) (``l`` when given, e.g. shared with other constraints)."""
        return self.l if self.l is not None else leg_geometry(self.x, self.y, self.p)[1]

    @property
    def theta(self):
        """Leg angle atan2(x - p, y) from the vertical (negative at touchdown)."""
        return leg_geometry(self.x, self.y, self.p)[2]

    @property
    def progress(self):
        """COP progress s = p - p(TD)."""
        return self.p - self.const["p_td"]


@dataclass(frozen=True)
class PathConstraint:
    """A law-specific inequality ``lower <= expr(stance) <= upper`` at the nodes of a phase.

    ``label`` names the NLP's constraint group (the phase label is appended); ``interior`` True:
    at interior mesh nodes and collocation points only (never at the touchdown/lift-off nodes,
    where duplicate inequalities break constraint qualification), False: at every node.
    """

    label: str
    expr: Callable[[Stance], Any]
    lower: float
    upper: float
    interior: bool = True


@dataclass(frozen=True)
class Plausibility:
    """One plausibility condition of a gait a biomechanist would accept (issue 12), as symbolic
    expressions at the nodes of a stance: ``lower <= expr(stance, foot) <= upper``.

    ``foot`` is the foot length per leg length (:data:`FOOT_LENGTH` by default)."""

    label: str
    expr: Callable[[Stance, Any], Any]
    lower: float
    upper: float


#: The plausibility of a moving COP (issue 12): it starts at the heel, moves forward (dp/dt >= 0,
#: from the stance's ``cop_speed``) and stays within a foot length ahead of the heel.
COP_PLAUSIBILITY: tuple[Plausibility, ...] = (
    Plausibility("COP not behind the heel (p - p(TD) >= 0)", lambda s, foot: s.progress, 0.0, INF),
    Plausibility("COP within a foot length (p - p(TD) <= foot)", lambda s, foot: s.progress - foot,
                 -INF, 0.0),
    Plausibility("COP moves forward (dp/dt >= 0)", lambda s, foot: s.cop_speed, 0.0, INF),
)


@dataclass(frozen=True)
class LawData:
    """A per-leg data field of a COP law (a curve rather than a number), carried in a CASE's
    ``params`` under ``name`` (one value for both legs, or ``{leg: value}``).

    ``parse(raw, where)`` validates a raw value (raising ValueError naming ``where``) and returns
    its ``size`` stance constants (NLP parameters; the law's equations read them as
    ``const[f"{name}[{m}]"]``).  ``example(leg params)``: a raw value for a leg with these
    parameters in a walking gait (examples, conformance tests).  ``schema``: the JSON Schema
    (draft 2020-12) of one leg's raw value, types and shapes only (``parse`` checks the rest);
    the package's published schemas are generated from it (:mod:`slipfit.schemagen`); None:
    any JSON value."""

    name: str
    size: int
    description: str
    parse: Callable[[Any, str], tuple[float, ...]]
    example: Callable[[Mapping[str, float]], Any] | None = None
    schema: Mapping[str, Any] | None = None

    @property
    def constant_names(self) -> tuple[str, ...]:
        return tuple(f"{self.name}[{m}]" for m in range(self.size))


def _none(_: Stance) -> Any:
    return ca.SX(0)


@dataclass(frozen=True)
class CopLaw:
    """Record of one COP law (see the module docstring for the kinds).

    Parameters
    ----------
    name, description : str
        CASE ``model.cop`` name and a one-line statement of the law.
    kind : LawKind
    params : tuple of ParamSpec
        Per-leg scalar parameters the law reads (registered with the law).
    stance_params : tuple of str
        Those of ``params`` that enter the stance equations (stance constants).
    data : LawData or None
        A per-leg curve the law reads (stance constants too).
    states : tuple of str
        Differential laws: their own per-stance states, named as ApexState fields.
    cop, cop_speed : callable(Stance) -> expr
        Fixed and differential laws: the COP and its speed.
    state_rhs : callable(Stance, ax) -> sequence
        Differential laws: time derivatives of ``states`` (``ax`` the COM's forward acceleration).
    touchdown_states : callable(leg params) -> tuple
        Differential laws: values of ``states`` at touchdown (also the default apex values).
    residual : callable(Stance) -> expr
        Algebraic laws: g = 0 defines p.
    progress : callable(theta, const) -> expr
        Algebraic laws: the COP progress p - p(TD) on the law at leg angle theta.
    regularity : str or None
        Algebraic laws whose DAE can turn singular: the text of dg/dp, which the simulator keeps
        > 0 (raising "<law> singularity <text> = v <= 0" otherwise).
    path_constraints : tuple of PathConstraint
        The NLP's law-specific path constraints (branch of a multi-valued law, regularity).
    conserves_energy : bool
        True for a COP that does no work (fixed pivot): periodic (x - p, y) imply a periodic vx,
        the return map lives at one energy, an asymmetric gait needs no extra free quantity.
    reversible : bool
        True when the law is symmetric about mid-stance (the COP's progress antisymmetric about
        theta = 0, as tan and omega2): a symmetric gait is then time-reversible and its vx repeats
        with (x - p, y); False: vx periodicity is imposed for symmetric gaits too (one more free
        quantity, like an asymmetric gait).
    easy_values : dict
        Parameter values from which this law's gaits are easiest to reach (homotopy start).
    template_values : dict
        Values of the free law parameters in a fit's template gait.
    example_values : dict
        Values of a walking gait with a visibly moving COP (examples, conformance tests).
    walking_box : dict name -> (lo, hi)
        Region of a fit's quasi-random starts where walking gaits exist on a fit's mesh.
    fit_free : tuple of str or None
        The parameters a cohort fit of this law frees (None: all of ``params``).
    fit_start : dict
        Start values of a cohort fit's free and fixed law parameters (a subject's own override).
    plausible : dict name -> (lo, hi)
        Parameter ranges whose COP moves forward and stays within :data:`FOOT_LENGTH` (the law's
        parameter form of :attr:`plausibility`; ``None`` for a bound meaning the foot length).
    plausibility : tuple of Plausibility
        Node-wise plausibility of the COP (COP progress forward and bounded by a foot).
    """

    name: str
    description: str
    kind: LawKind
    params: tuple[ParamSpec, ...] = ()
    stance_params: tuple[str, ...] = ()
    data: LawData | None = None
    states: tuple[str, ...] = ()
    cop: Callable[[Stance], Any] | None = None
    cop_speed: Callable[[Stance], Any] | None = None
    state_rhs: Callable[[Stance, Any], Sequence[Any]] | None = None
    touchdown_states: Callable[[Mapping[str, float]], tuple] | None = None
    residual: Callable[[Stance], Any] | None = None
    progress: Callable[[Any, Mapping[str, Any]], Any] | None = None
    regularity: str | None = None
    path_constraints: tuple[PathConstraint, ...] = ()
    conserves_energy: bool = False
    reversible: bool = True
    easy_values: Mapping[str, float] = field(default_factory=dict)
    template_values: Mapping[str, float] = field(default_factory=dict)
    example_values: Mapping[str, float] = field(default_factory=dict)
    walking_box: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    fit_free: tuple[str, ...] | None = None
    fit_start: Mapping[str, float] = field(default_factory=dict)
    plausible: Mapping[str, tuple[float | None, float | None]] = field(default_factory=dict)
    plausibility: tuple[Plausibility, ...] = COP_PLAUSIBILITY

    def __post_init__(self) -> None:
        names = self.param_names
        bad = [n for n in self.stance_params if n not in names]
        if bad:
            raise ValueError(f"COP law {self.name!r}: stance_params {bad} are not among its params {names}")
        need = {LawKind.FIXED: ("cop", "cop_speed"),
                LawKind.DIFFERENTIAL: ("cop", "cop_speed", "state_rhs", "touchdown_states"),
                LawKind.ALGEBRAIC: ("residual", "progress")}[LawKind(self.kind)]
        missing = [n for n in need if getattr(self, n) is None]
        if missing:
            raise ValueError(f"COP law {self.name!r} ({self.kind}) needs {missing}")
        if self.kind == LawKind.DIFFERENTIAL and not self.states:
            raise ValueError(f"COP law {self.name!r}: a differential law needs its states")
        bad = [n for n in self.states if n not in STATE_NAMES]
        if bad:
            raise ValueError(f"COP law {self.name!r}: states {bad} are not among {STATE_NAMES} (the "
                             "apex state's law fields)")
        for group in (self.easy_values, self.template_values, self.example_values,
                      self.walking_box, self.plausible, self.fit_start, self.fit_free or ()):
            extra = set(group) - set(names)
            if extra:
                raise ValueError(f"COP law {self.name!r}: values for {sorted(extra)}, not its params {names}")

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    @property
    def fit_free_names(self) -> tuple[str, ...]:
        return self.param_names if self.fit_free is None else tuple(self.fit_free)

    @property
    def is_algebraic(self) -> bool:
        return self.kind == LawKind.ALGEBRAIC

    @property
    def is_differential(self) -> bool:
        return self.kind == LawKind.DIFFERENTIAL

    @property
    def n_states(self) -> int:
        return len(self.states)

    def stance_constant_names(self) -> tuple[str, ...]:
        """Names of the stance constants of one leg under this law, in vector order."""
        data = self.data.constant_names if self.data is not None else ()
        return STANCE_COMMON + tuple(self.stance_params) + data

    @property
    def n_const(self) -> int:
        return len(self.stance_constant_names())

    def vx_independent(self, symmetric: bool) -> bool:
        """Whether a gait's vx periodicity is independent of (x - p, y) (SPEC sec. 3), so that it
        is imposed and one more quantity must be free: every moving COP in an asymmetric gait,
        and a symmetric gait of a law that is not ``reversible``."""
        return not self.conserves_energy and (not symmetric or not self.reversible)

    def return_map_coordinates(self) -> tuple[str, ...]:
        """ApexState fields of the apex return map (stability): (dx, y) at one energy for a law
        that conserves it, else (dx, y, vx), then the law's own states."""
        base = ("dx", "y") if self.conserves_energy else ("dx", "y", "vx")
        return base + tuple(self.states)

    def periodic_states(self) -> tuple[str, ...]:
        """ApexState fields a periodic gait repeats besides (dx, y, vx): the law's states."""
        return tuple(self.states)


@dataclass(frozen=True)
class TouchdownLaw:
    """Record of one touchdown law (SPEC section 5).

    Parameters
    ----------
    name, description : str
    params : tuple of ParamSpec
    angle : callable(vx, vy, leg params, normalised) -> expr
        The touchdown angle theta_td of a swing leg landing with COM velocity (vx, vy).
    state_dependent : bool
        The angle depends on the state at touchdown: the NLP has one angle variable per stance
        (constrained at its touchdown, labelled ``angle_label``) and its periodicity.
    event_parameter : callable(leg params, normalised) -> float
        Parameter q of the touchdown event of the chunked integrator.
    event : callable(y, vx, vy, q, normalised) -> expr
        Touchdown event function (zero at touchdown, decreasing).
    guess_angle : callable(leg params) -> float
        Touchdown angle assumed by an initial guess (scan of start apexes).
    lowest_apex : callable(angle) -> float
        Lowest apex height of that scan.
    template_values, example_values, walking_box, fit_free, fit_start, plausible : as in
        :class:`CopLaw`.
    """

    name: str
    description: str
    params: tuple[ParamSpec, ...]
    angle: Callable[[Any, Any, Mapping[str, Any], bool], Any]
    state_dependent: bool
    event_parameter: Callable[[Mapping[str, float], bool], float]
    event: Callable[[Any, Any, Any, Any, bool], Any]
    guess_angle: Callable[[Mapping[str, float]], float]
    lowest_apex: Callable[[float], float]
    angle_label: str = "touchdown angle"
    easy_values: Mapping[str, float] = field(default_factory=dict)
    template_values: Mapping[str, float] = field(default_factory=dict)
    example_values: Mapping[str, float] = field(default_factory=dict)
    walking_box: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    fit_free: tuple[str, ...] | None = None
    fit_start: Mapping[str, float] = field(default_factory=dict)
    plausible: Mapping[str, tuple[float | None, float | None]] = field(default_factory=dict)

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    @property
    def fit_free_names(self) -> tuple[str, ...]:
        return self.param_names if self.fit_free is None else tuple(self.fit_free)


# ---------------------------------------------------------------------------------------------
# Registries
# ---------------------------------------------------------------------------------------------

#: COP laws by name (registration order).
COP_LAWS: dict[str, CopLaw] = {}
#: Touchdown laws by name (registration order).
TOUCHDOWN_LAWS: dict[str, TouchdownLaw] = {}
#: Data fields of the registered COP laws by name (:class:`LawData`).
LAW_DATA: dict[str, LawData] = {}


def _register_params(owner: str, specs: Sequence[ParamSpec]) -> None:
    for s in specs:
        if s.name in STANCE_COMMON[:2] or s.name in LAW_DATA:
            raise ValueError(f"law {owner!r}: parameter name {s.name!r} is reserved")
        register_param(s)


def register_cop_law(law: CopLaw, *, replace: bool = False) -> CopLaw:
    """Add ``law`` (and its parameters and data field) to the registries; returns it.

    A name already registered raises ValueError unless ``replace``.
    """
    if law.name in COP_LAWS and not replace:
        raise ValueError(f"COP law {law.name!r} is already registered")
    if law.data is not None:
        owner = next((n for n, l in COP_LAWS.items() if l.data is not None and l.data.name == law.data.name
                      and n != law.name), None)
        if owner is not None or law.data.name in PARAM_SPECS:
            raise ValueError(f"COP law {law.name!r}: data field {law.data.name!r} is already used")
    _register_params(law.name, law.params)
    if law.data is not None:
        LAW_DATA[law.data.name] = law.data
    COP_LAWS[law.name] = law
    return law


def register_touchdown_law(law: TouchdownLaw, *, replace: bool = False) -> TouchdownLaw:
    """Add ``law`` (and its parameters) to the registries; returns it."""
    if law.name in TOUCHDOWN_LAWS and not replace:
        raise ValueError(f"touchdown law {law.name!r} is already registered")
    _register_params(law.name, law.params)
    TOUCHDOWN_LAWS[law.name] = law
    return law


def unregister_cop_law(name: str) -> CopLaw:
    """Remove a COP law (and the parameters and data field only it had) from the registries.

    Phase models and NLPs already built for it stay valid; new ones can no longer name it."""
    law = COP_LAWS.pop(name)
    _drop_params(law.params)
    if law.data is not None:
        LAW_DATA.pop(law.data.name, None)
    return law


def unregister_touchdown_law(name: str) -> TouchdownLaw:
    """Remove a touchdown law (and the parameters only it had) from the registries."""
    law = TOUCHDOWN_LAWS.pop(name)
    _drop_params(law.params)
    return law


def _drop_params(specs: Sequence[ParamSpec]) -> None:
    used = {p.name for law in (*COP_LAWS.values(), *TOUCHDOWN_LAWS.values()) for p in law.params}
    for s in specs:
        if s.name not in used and PARAM_SPECS.get(s.name) == s:
            del PARAM_SPECS[s.name]


def cop_law(name: str) -> CopLaw:
    """The record of COP law ``name`` (ValueError naming the choices otherwise)."""
    try:
        return COP_LAWS[name]
    except (KeyError, TypeError):
        raise ValueError(f"model.cop = {name!r} is not a COP law; choose one of {list(COP_LAWS)}") from None


def touchdown_law(name: str) -> TouchdownLaw:
    """The record of touchdown law ``name`` (ValueError naming the choices otherwise)."""
    try:
        return TOUCHDOWN_LAWS[name]
    except (KeyError, TypeError):
        raise ValueError(f"model.touchdown = {name!r} is not a touchdown law; choose one of "
                         f"{list(TOUCHDOWN_LAWS)}") from None


def _laws_of(config) -> list:
    if config is None:
        return list(TOUCHDOWN_LAWS.values()) + list(COP_LAWS.values())
    return [TOUCHDOWN_LAWS[config.touchdown], COP_LAWS[config.cop]]


def template_values(config=None) -> dict[str, float]:
    """Values of a fit's template gait: the spring's and those of ``config``'s laws (of every
    registered law when ``config`` is None)."""
    out = dict(SPRING_TEMPLATE)
    for law in _laws_of(config):
        out.update(law.template_values)
    return out


def walking_box(config=None) -> dict[str, tuple[float, float]]:
    """Region of a fit's quasi-random starts: the spring's and that of ``config``'s laws (every
    registered law when ``config`` is None); parameters without an entry use their fit bounds."""
    out = dict(SPRING_WALKING_BOX)
    for law in _laws_of(config):
        out.update(law.walking_box)
    return out


#: COP law of a fit when neither the subject nor the options name one: omega2, the thesis' law
#: for hemiparetic gait (ch. 4); the touchdown law is the first registered (a fixed angle).
FIT_DEFAULT_COP = "omega2"


def fit_default_model() -> dict[str, str]:
    """The ``model`` laws of a fit when nothing names them (see :data:`FIT_DEFAULT_COP`)."""
    return {"cop": FIT_DEFAULT_COP, "touchdown": next(iter(TOUCHDOWN_LAWS))}


def cop_law_names() -> tuple[str, ...]:
    """Names of the registered COP laws (for messages and command-line help)."""
    return tuple(COP_LAWS)


def touchdown_law_names() -> tuple[str, ...]:
    """Names of the registered touchdown laws."""
    return tuple(TOUCHDOWN_LAWS)


def stance_constants(law: CopLaw, p_td, theta_td, leg_params: Mapping[str, Any],
                     leg_data: Sequence[Any] = ()) -> list:
    """Stance-constant vector of one leg for one stance (:meth:`CopLaw.stance_constant_names`).

    ``leg_params``: the leg's parameters by name (numbers or symbols); ``leg_data``: the
    constants of the law's data field for this leg (numbers or symbols)."""
    out = [p_td, theta_td] + [leg_params[s.name] for s in SPRING_PARAMS]
    out += [leg_params[n] for n in law.stance_params]
    if law.data is not None:
        if len(leg_data) != law.data.size:
            raise ValueError(f"COP law {law.name!r} needs {law.data.size} constants of "
                             f"{law.data.name}, got {len(leg_data)}")
        out += list(leg_data)
    return out


# ---------------------------------------------------------------------------------------------
# Parameters of the built-in laws (registered in this order: the order of the NLP's parameters)
# ---------------------------------------------------------------------------------------------

TD_ANGLE = ParamSpec("td_angle", "angle", math.radians(20.0), 0.0, math.pi / 2, True, True,
                     (math.radians(1.0), math.radians(35.0)),
                     "touchdown angle theta_td from the vertical, rad")
D = ParamSpec("d", "length", 0.15, 0.0, 0.35, True, False, (0.02, 0.35),
              "COP displacement of the tan law, per leg length")
N_GAMMA = ParamSpec("n_gamma", "dimensionless", 4.0, 2.0, INF, True, True, (2.1, 4.0),
                    "tan-law shape factor: gamma = 2 pi / (n_gamma d)")
MU = ParamSpec("mu", "length_per_angle", 0.0, -1.0, INF, True, True, (-0.9, 2.0),
               "omega2 slope of COP progress against theta, per leg length per rad")
U_TD = ParamSpec("u_td", "speed", 0.0, -INF, INF, True, True, (-1.0, 1.0),
                 "omega1 COP speed at touchdown")
RHO = ParamSpec("rho", "dimensionless", 0.2, 0.0, 1.0, True, True, (0.01, 0.99),
                "VBLA ratio of velocity to gravity direction (eq. 4.9)")
for _spec in (TD_ANGLE, D, N_GAMMA, MU, U_TD, RHO):
    register_param(_spec)


# ---------------------------------------------------------------------------------------------
# COP laws
# ---------------------------------------------------------------------------------------------

def tan_shape(theta_td, d, n_gamma):
    """``(alpha, gamma)`` of the tan law: gamma = 2 pi/(n_gamma d), alpha = theta_td/tan(gamma d/2)."""
    gamma = 2 * ca.pi / (n_gamma * d)
    alpha = theta_td / ca.tan(gamma * d / 2)
    return alpha, gamma


def tan_residual(x, y, p, p_td, theta_td, d, n_gamma):
    """Algebraic tan law (eq. 3.8-3.9) as g = theta - alpha tan(gamma (s - d/2)) = 0."""
    alpha, gamma = tan_shape(theta_td, d, n_gamma)
    _, _, theta = leg_geometry(x, y, p)
    return theta - alpha * ca.tan(gamma * (p - p_td - d / 2))


def tan_progress(theta, theta_td, d, n_gamma):
    """Explicit inverse of the tan law: COP progress s = p - p_td at leg angle theta."""
    alpha, gamma = tan_shape(theta_td, d, n_gamma)
    return d / 2 + ca.atan(theta / alpha) / gamma


def omega2_residual(x, y, p, p_td, theta_td, mu):
    """Algebraic omega2 law g = (p - p_td) - mu (theta + theta_td) = 0 (sec. 4.2, SPEC 4)."""
    _, _, theta = leg_geometry(x, y, p)
    return (p - p_td) - mu * (theta + theta_td)


def _tan_branch(s: Stance):
    c = s.const
    half = c["n_gamma"] * c["d"] / 4
    return (s.p - c["p_td"] - c["d"] / 2) / half


def _omega2_regular(s: Stance):
    return 1 + s.const["mu"] * s.y / s.length**2


FIXED = CopLaw(
    name="fixed", description="fixed pivot: p = p(TD)", kind=LawKind.FIXED,
    cop=lambda s: s.const["p_td"], cop_speed=_none, conserves_energy=True,
    plausibility=())

TAN = CopLaw(
    name="tan",
    description="heeled transition curve (eq. 3.8-3.9): theta = alpha tan(gamma (p - p(TD) - d/2))",
    kind=LawKind.ALGEBRAIC, params=(D, N_GAMMA), stance_params=("d", "n_gamma"),
    residual=lambda s: tan_residual(s.x, s.y, s.p, s.const["p_td"], s.const["theta_td"],
                                    s.const["d"], s.const["n_gamma"]),
    progress=lambda theta, c: tan_progress(theta, c["theta_td"], c["d"], c["n_gamma"]),
    # the COP stays on the main branch of the tan law, between its poles at
    # s - d/2 = +-n_gamma d/4 (other branches solve the residual too)
    path_constraints=(PathConstraint("tan COP on its main branch", _tan_branch, -0.999, 0.999,
                                     interior=False),),
    easy_values={"n_gamma": 4.0}, template_values={"d": 0.1, "n_gamma": 4.0},
    example_values={"d": 0.1, "n_gamma": 4.0},
    # n_gamma is weakly determined by spatio-temporal targets: a cohort fit keeps it at 3
    fit_free=("d",), fit_start={"d": 0.15, "n_gamma": 3.0},
    plausible={"d": (0.0, None)})

OMEGA1 = CopLaw(
    name="omega1", description="COP sway (sec. 4.2): d2p/dt2 = d2x/dt2, dp/dt(TD) = u_td",
    kind=LawKind.DIFFERENTIAL, params=(U_TD,), states=("cop_progress", "cop_speed"),
    cop=lambda s: s.const["p_td"] + s.states["cop_progress"],
    cop_speed=lambda s: s.states["cop_speed"],
    state_rhs=lambda s, ax: [s.states["cop_speed"], ax],  # COP acceleration equals COM acceleration
    touchdown_states=lambda lp: (0.0, lp["u_td"]),
    easy_values={"u_td": 0.0}, template_values={"u_td": 0.0}, example_values={"u_td": 0.05},
    fit_start={"u_td": 0.0},
    walking_box={"u_td": (-0.3, 0.3)}, plausible={"u_td": (0.0, None)})

OMEGA2 = CopLaw(
    name="omega2", description="linear regression (sec. 4.2): p - p(TD) = mu (theta + theta_td)",
    kind=LawKind.ALGEBRAIC, params=(MU,), stance_params=("mu",),
    residual=lambda s: omega2_residual(s.x, s.y, s.p, s.const["p_td"], s.const["theta_td"],
                                       s.const["mu"]),
    progress=lambda theta, c: c["mu"] * (theta + c["theta_td"]),
    regularity="1 + mu y / l^2",
    path_constraints=(PathConstraint("omega2 DAE regular (1 + mu y/l^2 > 0)", _omega2_regular,
                                     0.05, INF),),
    easy_values={"mu": 0.0}, template_values={"mu": 0.0}, example_values={"mu": 0.15},
    fit_start={"mu": 0.0},
    walking_box={"mu": (-0.6, 0.6)}, plausible={"mu": (0.0, None)})

for _law in (FIXED, TAN, OMEGA1, OMEGA2):
    register_cop_law(_law)


# ---------------------------------------------------------------------------------------------
# Touchdown laws
# ---------------------------------------------------------------------------------------------

def vbla_angle(vx, vy, rho, normalised: bool = True):
    """VBLA touchdown angle (eq. 4.9): O = rho v_hat + (1 - rho)(0, -1), theta = atan2(O_x, -O_y)."""
    if normalised:
        v = ca.sqrt(vx**2 + vy**2)
        ux, uy = vx / v, vy / v
    else:
        ux, uy = vx, vy
    ox = rho * ux
    oy = rho * uy - (1 - rho)
    return ca.atan2(ox, -oy)


ANGLE = TouchdownLaw(
    name="angle", description="fixed touchdown angle theta_td per leg", params=(TD_ANGLE,),
    angle=lambda vx, vy, lp, normalised: lp["td_angle"], state_dependent=False,
    event_parameter=lambda lp, normalised: math.cos(lp["td_angle"]),
    event=lambda y, vx, vy, q, normalised: y - q,
    guess_angle=lambda lp: lp["td_angle"], lowest_apex=lambda th: math.cos(th) + 1e-3,
    template_values={"td_angle": 0.35}, example_values={"td_angle": 0.35},
    walking_box={"td_angle": (0.15, 0.6)},
    plausible={"td_angle": (math.radians(1.0), math.radians(20.0))})

VBLA = TouchdownLaw(
    name="vbla",
    description="velocity-based leg adjustment (eq. 4.9): O = rho v_hat + (1 - rho) (0, -1)",
    params=(RHO,),
    angle=lambda vx, vy, lp, normalised: vbla_angle(vx, vy, lp["rho"], normalised),
    state_dependent=True, angle_label="VBLA angle",
    event_parameter=lambda lp, normalised: lp["rho"],
    event=lambda y, vx, vy, q, normalised: y - ca.cos(vbla_angle(vx, vy, q, normalised)),
    # the scan of start apexes assumes the (unused) td_angle parameter's angle
    guess_angle=lambda lp: lp["td_angle"], lowest_apex=lambda th: 0.85,
    template_values={"rho": 0.3}, example_values={"rho": 0.3}, fit_start={"rho": 0.3})

for _law in (ANGLE, VBLA):
    register_touchdown_law(_law)


# ---------------------------------------------------------------------------------------------
# measured: the COP follows a smooth monotone profile of the leg angle, given as data
# ---------------------------------------------------------------------------------------------
# CASE form (SPEC section 9 extended): params.cop_profile = {"phi": [rad...], "progress": [l0...]}
# or {"span": rad, "slope": l0/rad, "weights": [MEASURED_STEPS x l0]} (the fit's constants
# themselves), one profile for both legs or {leg: profile}.  phi = theta + theta_td is the leg angle swept
# since touchdown (>= 0, increasing), progress = p - p(TD) the COP's travel (non-dimensional, per
# leg length).  The model's curve S is the least-squares fit of these samples in a smooth,
# monotone basis (a slope and MEASURED_STEPS tanh steps with non-negative weights: monotone and
# S(0) = 0 by construction); knots given by a user are first joined by a monotone cubic (PCHIP).
# The samples are kept as given (Params.to_dict); the fit's constants are NLP parameters, so one
# built NLP serves every profile.  A symmetric gait imposes (x - p, y) only (the law is taken as
# reversible, like omega2): a profile whose COP does net work over a symmetric step has no
# symmetric periodic gait, and its re-simulation then fails the periodicity check.

#: Number of smooth steps of the measured profile (its stance constants: span, slope, weights).
MEASURED_STEPS = 8
#: Largest deviation of the monotone fit from the samples, as a share of their progress range.
MEASURED_MAX_DEVIATION = 0.1


def measured_basis(phi, span, steps: int = MEASURED_STEPS) -> list:
    """Basis of the measured profile at leg-angle sweep ``phi`` (numbers or symbols): ``phi``
    itself, then ``steps`` smooth steps s_m(phi) - s_m(0) with s_m(u) = (1 + tanh((u - c_m)/h))/2,
    c_m = (m - 1/2) span/steps, h = span/steps (each increasing, zero at phi = 0)."""
    symbolic = any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in (phi, span))
    tanh = ca.tanh if symbolic else np.tanh
    d = span / steps
    out = [phi]
    for m in range(steps):
        c = (m + 0.5) * d
        out.append(0.5 * (tanh((phi - c) / d) - tanh(-c / d)))
    return out


def measured_progress(phi, const: Mapping[str, Any]):
    """COP progress S(phi) of the measured law from its stance constants (numbers or symbols)."""
    k = [const[f"cop_profile[{m}]"] for m in range(MEASURED_STEPS + 2)]
    b = measured_basis(phi, k[0])
    return sum(w * f for w, f in zip(k[1:], b))


def measured_constants(phi, progress, where: str = "cop_profile") -> tuple[float, ...]:
    """Constants ``(span, slope, w_1..w_M)`` of the smooth monotone profile through samples of
    COP progress against the leg-angle sweep (non-negative least squares; ValueError naming
    ``where`` when the samples are not a forward profile the basis can follow)."""
    from scipy.interpolate import PchipInterpolator
    from scipy.optimize import nnls

    try:
        phi = np.asarray(phi, dtype=float).ravel()
        s = np.asarray(progress, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{where}: phi and progress must be lists of numbers") from None
    if phi.size != s.size or phi.size < 2:
        raise ValueError(f"{where}: phi and progress need the same length >= 2, got {phi.size} "
                         f"and {s.size}")
    if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(s))):
        raise ValueError(f"{where}: phi and progress must be finite numbers")
    if phi[0] < 0 or np.any(np.diff(phi) <= 0):
        raise ValueError(f"{where}.phi must start at >= 0 rad and increase strictly, got {phi.tolist()}")
    span = float(phi[-1])
    if span < 1e-3:
        raise ValueError(f"{where}.phi spans {span!r} rad: too small a leg-angle sweep")
    if phi.size < 4 * MEASURED_STEPS:  # knots: join them by a monotone cubic first
        xs = np.linspace(phi[0], span, 8 * MEASURED_STEPS)
        ys = PchipInterpolator(phi, s)(xs)
        if phi[0] > 0:
            xs, ys = np.concatenate([[0.0], xs]), np.concatenate([[0.0], ys])
    else:
        xs, ys = phi, s
    A = np.column_stack(measured_basis(xs, span))
    ridge = 1e-4 * np.eye(A.shape[1])
    w, _ = nnls(np.vstack([A, ridge]), np.concatenate([ys, np.zeros(A.shape[1])]))
    dev = np.abs(np.column_stack(measured_basis(phi, span)) @ w - s)
    rng = max(float(np.ptp(s)), 1e-3)
    if dev.max() > MEASURED_MAX_DEVIATION * rng:
        k = int(np.argmax(dev))
        raise ValueError(f"{where}: not a forward COP profile (p - p(TD) must start at 0 and not "
                         f"decrease): its monotone fit misses the sample at phi = {phi[k]:.4g} by "
                         f"{dev[k]:.3g} l0 (> {MEASURED_MAX_DEVIATION:.0%} of the range {rng:.3g})")
    return (span,) + tuple(float(v) for v in w)


def _parse_cop_profile(raw: Any, where: str) -> tuple[float, ...]:
    if isinstance(raw, Mapping) and set(raw) == {"phi", "progress"}:
        return measured_constants(raw["phi"], raw["progress"], where)
    if isinstance(raw, Mapping) and set(raw) == {"span", "slope", "weights"}:
        try:
            span, slope = float(raw["span"]), float(raw["slope"])
            w = [float(v) for v in raw["weights"]]
        except (TypeError, ValueError):
            raise ValueError(f"{where}: span, slope and weights must be numbers") from None
        if len(w) != MEASURED_STEPS:
            raise ValueError(f"{where}.weights needs {MEASURED_STEPS} values, got {len(w)}")
        if not (math.isfinite(span) and span > 0):
            raise ValueError(f"{where}.span = {raw['span']!r} must be a positive number (rad)")
        if not all(math.isfinite(v) and v >= 0 for v in [slope] + w):
            raise ValueError(f"{where}: slope and weights must be finite and >= 0 (a monotone "
                             f"profile), got slope {slope!r}, weights {w!r}")
        return (span, slope) + tuple(w)
    raise ValueError(f"{where} must be samples {{'phi': [rad...], 'progress': [l0...]}} or "
                     f"coefficients {{'span': rad, 'slope': l0/rad, 'weights': [{MEASURED_STEPS} x l0]}}, "
                     f"got {raw!r}")


def cop_profile_from_samples(phi, progress, bins: int = 24) -> dict[str, list[float]]:
    """A ``cop_profile`` (CASE form) from samples of one or several stances: COP progress
    p - p(TD) (l0) against the leg-angle sweep theta + theta_td (rad), e.g. from a subject's
    ingested COP and COM.  Samples are binned on phi; each bin gives its median."""

    phi = np.asarray(phi, dtype=float).ravel()
    s = np.asarray(progress, dtype=float).ravel()
    ok = np.isfinite(phi) & np.isfinite(s) & (phi >= 0)
    phi, s = phi[ok], s[ok]
    if phi.size < 4:
        raise ValueError(f"COP samples: need at least 4 finite samples with phi >= 0, got {phi.size}")
    edges = np.linspace(0.0, float(phi.max()), bins + 1)
    out_phi, out_s = [0.0], [0.0]
    for a, b in zip(edges[:-1], edges[1:]):
        m = (phi > a) & (phi <= b)
        if m.any():
            out_phi.append(float(np.median(phi[m])))
            out_s.append(float(np.median(s[m])))
    return {"phi": out_phi, "progress": out_s}


_NUMBERS = {"type": "array", "items": {"type": "number"}, "x-expected": "a list of numbers"}
#: JSON Schema of one leg's cop_profile (the two forms :func:`_parse_cop_profile` takes).
_COP_PROFILE_SCHEMA = {
    "x-expected": "samples {phi, progress} or coefficients {span, slope, weights}",
    "anyOf": [
        {"type": "object", "x-expected": "samples {phi, progress}",
         "properties": {"phi": {**_NUMBERS, "description": "leg angle swept since touchdown, "
                                                             "theta + theta_td (rad), increasing"},
                        "progress": {**_NUMBERS, "description": "COP travel p - p(TD) (l0)"}},
         "required": ["phi", "progress"], "additionalProperties": False},
        {"type": "object", "x-expected": "coefficients {span, slope, weights}",
         "properties": {"span": {"type": "number", "description": "leg-angle sweep of the basis (rad)"},
                        "slope": {"type": "number", "description": "linear coefficient (l0/rad)"},
                        "weights": {**_NUMBERS, "minItems": MEASURED_STEPS,
                                    "maxItems": MEASURED_STEPS,
                                    "description": "weights of the smooth steps (l0)"}},
         "required": ["span", "slope", "weights"], "additionalProperties": False},
    ],
}

COP_PROFILE = LawData(
    "cop_profile", MEASURED_STEPS + 2,
    "a COP profile: COP travel p - p(TD) against the leg angle swept since touchdown, "
    "theta + theta_td, as samples {'phi': [rad], 'progress': [l0]} or coefficients {'span': rad, "
    "'slope': l0/rad, 'weights': [l0]} of the smooth monotone basis",
    _parse_cop_profile,
    schema=_COP_PROFILE_SCHEMA,
    # a heel-to-toe roll, fastest at mid-stance (weights symmetric about the middle of a sweep of
    # twice the touchdown angle: a reversible profile, whose periodic gaits exist)
    example=lambda lp: {"span": 2 * lp["td_angle"], "slope": 0.03,
                        "weights": [0.0, 0.005, 0.015, 0.03, 0.03, 0.015, 0.005, 0.0]})

MEASURED = CopLaw(
    name="measured",
    description="measured profile: p - p(TD) = S(theta + theta_td), S smooth and monotone (data)",
    kind=LawKind.ALGEBRAIC, data=COP_PROFILE,
    residual=lambda s: s.progress - measured_progress(s.theta + s.const["theta_td"], s.const),
    progress=lambda theta, c: measured_progress(theta + c["theta_td"], c))

register_cop_law(MEASURED)

#: The laws slipfit ships, as registered at import (a law registered later, or one replacing a
#: built-in under its name, is not among them: e.g. NLPs of its structure are not disk-cached).
BUILTIN_COP_LAWS: dict[str, CopLaw] = dict(COP_LAWS)
BUILTIN_TOUCHDOWN_LAWS: dict[str, TouchdownLaw] = dict(TOUCHDOWN_LAWS)
