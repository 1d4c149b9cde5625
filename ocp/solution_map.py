"""Solution maps: where periodic gaits exist over two quantities (thesis Fig. 3.9 as data).

:func:`solution_map` solves the periodic gait of a CASE at every point of a grid over two
quantities (model parameters such as ``k`` and ``td_angle``, or the case's gait quantity
``apex_speed``/``energy``), marching outward from the case's own values and warm-starting each
point from the nearest solved one (build once, solve many:
:class:`slipfit.ocp.solve.GaitProblem`), and returns a tidy DataFrame, one row per grid point:
whether a verified periodic gait was found and the chosen outputs (e.g. walking speed), plus any
pseudo-output the caller computes from a point's solution (``point_outputs``; the report's mean
fit error against a subject's targets, :mod:`slipfit.fits.report.maps`).  The fits layer draws
it (:func:`slipfit.fits.report.plots.plot_solution_map`).

``workers=N`` solves the map by row-parallel continuation instead (:mod:`slipfit.ocp.map_rows`:
one row of y per task on the package's process pool, each marched along x from its own cold seed,
rows re-seeded from their neighbours), and ``stability=True`` adds the apex return map's largest
|eigenvalue| and stable or not (``slipfit map``, thesis Fig. 3.9).

"Not solved" means that no verified periodic gait was found from the nearest solved neighbour
(nor, where there is none next to the point, from a cold start: a forward-simulation guess);
like the thesis' own search it is evidence, not proof, that none exists there.

All model quantities are non-dimensional (SPEC section 1); SI columns (``<output>_si``) are added
when the CASE has a ``subject`` scale (or a ``scale`` is given).
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from slipfit.models.case import GAIT_QUANTITIES, Case, parse_case
from slipfit.models.outputs import OUTPUT_KINDS, output_unit, outputs_to_si
from slipfit.models.params import PARAM_SPECS, Params
from slipfit.models.stability import return_map_eigenvalues
from slipfit.models.units import Scale

from .solve import GaitProblem, GaitResult

APEX_COLUMNS = ("leg", "dx", "y", "vx", "cop_progress", "cop_speed", "theta_td")
#: Status of a grid point not attempted within the time budget.
SKIPPED = "skipped"
#: Status of a grid point the row-parallel continuation never reached (no solved point within
#: reach along its row or in a neighbouring row; :mod:`slipfit.ocp.map_rows`).
NOT_REACHED = "not_reached"


@dataclass(frozen=True)
class PointOutput:
    """A pseudo-output of a map point computed by the caller from its solved result.

    Attributes
    ----------
    value : callable
        ``value(result, scale) -> float`` of a solved :class:`~slipfit.ocp.solve.GaitResult`
        (``scale``: the map's :class:`~slipfit.models.units.Scale`, or None).
    unit : str
        Its unit (the same in the non-dimensional and the SI column: there is only one).
    """

    value: Callable[[GaitResult, Scale | None], float]
    unit: str


# ---------------------------------------------------------------------- axes
def _split(name: str) -> tuple[str, str | None]:
    base, _, leg = name.partition(".")
    return base, (leg or None)


def check_axis(case: Case, name: str) -> None:
    """Raise ValueError unless ``name`` is a quantity the case's model reads.

    Parameters
    ----------
    case : Case
        Parsed CASE.
    name : str
        ``"k"`` (both legs), ``"k.LEG"`` (one leg of an asymmetric gait), or the case's gait
        quantity (``"apex_speed"`` or ``"energy"``).
    """
    if name in GAIT_QUANTITIES:
        if name != case.gait_quantity:
            raise ValueError(f"map axis {name!r}: the case fixes {case.gait_quantity!r}, not {name!r}")
        return
    base, leg = _split(name)
    if base not in PARAM_SPECS:
        raise ValueError(f"map axis {name!r} is not a parameter {list(PARAM_SPECS)} or the gait "
                         f"quantity {case.gait_quantity!r}")
    if base not in case.config.used_params:
        raise ValueError(f"map axis {name!r}: model cop={case.config.cop!r}, touchdown="
                         f"{case.config.touchdown!r} does not use {base!r}")
    if leg is not None:
        if leg not in case.config.legs:
            raise ValueError(f"map axis {name!r}: leg {leg!r} is not one of {list(case.config.legs)}")
        if case.config.symmetric:
            raise ValueError(f"map axis {name!r} changes one leg of a symmetric gait; use {base!r}")


def case_value(case: Case, name: str) -> float:
    """The case's own value of map quantity ``name`` (first leg for a both-legs parameter)."""
    if name in GAIT_QUANTITIES:
        return float(case.gait_value)
    base, leg = _split(name)
    return float(case.params.get(base, leg or case.config.legs[0]))


def point_params(case: Case, values: Mapping[str, float]) -> tuple[Params, float]:
    """Parameters and gait value of one grid point: the case's with ``values`` replaced.

    Returns
    -------
    params : Params
        Validated (ValueError naming ``name.leg`` if a value is outside its range).
    gait_value : float
        Apex speed or energy (non-dimensional).
    """
    upd: dict[str, dict[str, float]] = {}
    gv = float(case.gait_value)
    for name, v in values.items():
        if name in GAIT_QUANTITIES:
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"map axis {name} = {v!r} must be a positive number")
            gv = float(v)
            continue
        base, leg = _split(name)
        for lg in ([leg] if leg else case.config.legs):
            upd.setdefault(base, {})[lg] = float(v)
    return case.params.replace(upd), gv


def default_axes(case: Mapping[str, Any] | Case, n: int = 6, *, span: float = 1.4
                 ) -> tuple[tuple[str, np.ndarray], tuple[str, np.ndarray]]:
    """A small grid around the case's own values, as the report draws it.

    x: relative stiffness ``k`` from k/span to k*span (geometric); y: ``td_angle`` from
    theta/span to theta*span (or ``rho`` +- 0.15 under VBLA touchdown), clipped to the thesis'
    fit bounds.  Asymmetric gaits vary the first leg (``k.LEG``).

    Parameters
    ----------
    case : dict or Case
    n : int
        Points per axis.
    span : float
        Factor (> 1) of the range around the case's value.
    """
    c = case if isinstance(case, Case) else parse_case(map_case(case))
    suffix = "" if c.config.symmetric else f".{c.config.legs[0]}"
    k = case_value(c, "k" + suffix)
    lo, hi = PARAM_SPECS["k"].fit_bounds
    xs = np.geomspace(max(lo, k / span), min(hi, k * span), n)
    # y: the touchdown law's (first) parameter: an angle scaled by span, a ratio +- 0.15
    pname = c.config.touchdown_law.param_names[0]
    spec = PARAM_SPECS[pname]
    name = pname + suffix
    v = case_value(c, name)
    lo, hi = spec.fit_bounds
    if spec.kind == "angle":
        ys = np.linspace(max(lo, v / span), min(hi, v * span), n)
    else:
        ys = np.linspace(max(lo, v - 0.15), min(hi, v + 0.15), n)
    return ("k" + suffix, xs), (name, ys)


def map_case(case: Mapping[str, Any]) -> dict[str, Any]:
    """The CASE with no free parameters (every grid point solves for fixed values)."""
    out = copy.deepcopy(dict(case))
    out["free"] = [f for f in out.get("free") or [] if f in GAIT_QUANTITIES]
    return out


# ---------------------------------------------------------------------- outputs of a point
def _point_outputs(res: GaitResult, names: Sequence[str], leg: str, scale: Scale | None,
                   extra: Mapping[str, PointOutput]) -> dict[str, float]:
    out: dict[str, float] = {}
    o = res.gait.outputs([n for n in names if n not in extra])  # only those reported
    o_si = outputs_to_si(o, scale) if scale is not None else None
    for name in names:
        if name in extra:
            out[name] = float(extra[name].value(res, scale))
            continue
        v = o[name]
        out[name] = float(v[leg] if isinstance(v, dict) else v)
        if o_si is not None:
            v = o_si[name]
            out[f"{name}_si"] = float(v[leg] if isinstance(v, dict) else v)
    return out


def _check_outputs(names: Sequence[str], extra: Mapping[str, PointOutput]) -> None:
    for name in names:
        if name not in OUTPUT_KINDS and name not in extra:
            raise ValueError(f"output {name!r} is not a gait output {sorted(OUTPUT_KINDS)}"
                             + (f" or one of {sorted(extra)}" if extra else ""))


def _grid_position(value: float, vals: np.ndarray) -> float:
    """Fractional grid index of ``value`` among the sorted or unsorted grid ``vals``."""
    order = np.argsort(vals)
    return float(np.interp(value, vals[order], order.astype(float))) if vals.size > 1 else 0.0


def _serpentine(nx: int, ny: int) -> list[tuple[int, int]]:
    """Grid indices (i along x, j along y), rows of y in alternating x direction."""
    order = []
    for j in range(ny):
        xs = range(nx) if j % 2 == 0 else range(nx - 1, -1, -1)
        order.extend((i, j) for i in xs)
    return order


def _outward(nx: int, ny: int, u0: float, v0: float) -> list[tuple[int, int]]:
    """Grid indices ordered by distance from the grid position (u0, v0) of the seed solution
    (serpentine order on ties), so that most points have a solved neighbour to warm-start from."""
    order = _serpentine(nx, ny)
    rank = {p: k for k, p in enumerate(order)}
    return sorted(order, key=lambda p: (round(math.hypot(p[0] - u0, p[1] - v0), 9), rank[p]))


# ---------------------------------------------------------------------- marching
_ADJACENT = 1.0 + 1e-9
MAX_WARM = 3
"""Solved neighbours (within one grid step) a failing point is warm-started from per sweep."""


def _attempt(problem, params: Params, gv: float, sources: list, cold: bool,
             ipopt: Mapping[str, Any] | None = None) -> tuple[Any, str, int]:
    """Solve one point from each warm source in turn (IPOPT options ``ipopt`` on top of the
    problem's), then (``cold``) from a cold start.  Returns (result, start, number of solves)."""
    res = None
    for n, src in enumerate(sources, 1):
        r = problem.solve(params, gv, warm=src, warm_duals=False, ipopt=ipopt)
        if r.solved:
            return r, "warm", n
        res = res or r
    n = len(sources)
    if cold or res is None:
        r = problem.solve(params, gv, homotopy=False)
        if r.solved or res is None:
            return r, "cold", n + 1
        return res, "warm+cold", n + 1
    return res, "warm", n


def _march(problem, grid: Mapping[tuple[int, int], tuple[Params, float]],
           order: list[tuple[int, int]], solved: dict[tuple[float, float], Any],
           cold_retry: bool | str, sweeps: int = 2,
           deadline: float = math.inf, reach: float = math.inf,
           ipopt: Mapping[str, Any] | None = None) -> dict[tuple[int, int], tuple]:
    """Solve the grid points in ``order``, warm-starting from solved ones (``solved`` grows).

    The first sweep tries the nearest solved point, or up to :data:`MAX_WARM` solved neighbours
    within one grid step; later sweeps retry the unsolved points from neighbours solved since.
    No solve starts after ``deadline`` (``time.perf_counter()`` value); points never tried are
    left out.  ``reach``: a point with no solved one within this many grid steps (Chebyshev)
    is left out of the first sweep too (:mod:`.map_rows`); ``ipopt``: IPOPT options of the
    warm solves (:mod:`.map_rows` caps their iterations).  Returns ``{(i, j): (result, start, attempts, wall_s)}``.
    """
    tried: dict[tuple[int, int], set] = {p: set() for p in order}
    out: dict[tuple[int, int], tuple] = {}
    for sweep in range(sweeps):
        progress = False
        for p in order:
            if p in out and out[p][0].solved:
                continue
            if time.perf_counter() > deadline:
                return out
            cand = sorted((max(abs(k[0] - p[0]), abs(k[1] - p[1])), -n, k)
                          for n, k in enumerate(solved) if k not in tried[p])
            near = [c for c in cand if c[0] <= _ADJACENT][:MAX_WARM]
            if sweep == 0:
                near = near or [c for c in cand[:1] if c[0] <= reach]
                if not near and reach < math.inf:
                    continue
                cold = cold_retry is True or (cold_retry == "auto" and not (
                    cand and cand[0][0] <= _ADJACENT))
            elif not near:
                continue
            else:
                cold = False
            tp = time.perf_counter()
            res, start, n = _attempt(problem, *grid[p], [solved[c[2]] for c in near], cold, ipopt)
            tried[p].update(c[2] for c in near)
            _, _, n0, w0 = out.get(p, (None, None, 0, 0.0))
            out[p] = (res, start, n0 + n, w0 + time.perf_counter() - tp)
            if res.solved:
                solved[(float(p[0]), float(p[1]))] = res
                progress = True
        if not progress:
            break
    return out


# ---------------------------------------------------------------------- the map
def solution_map(case: Mapping[str, Any], x: tuple[str, Sequence[float]] | None = None,
                 y: tuple[str, Sequence[float]] | None = None,
                 output: str | Sequence[str] = "speed", *, scale: Scale | None = None,
                 point_outputs: Mapping[str, PointOutput] | None = None,
                 leg: str | None = None, options: Mapping[str, Any] | None = None,
                 cold_retry: bool | str = "auto", time_budget_s: float | None = None,
                 workers: int | None = None, stability: bool = False,
                 progress: bool = False, probe: int = 0) -> pd.DataFrame:
    """Solve the periodic gait at every grid point over two quantities (thesis Fig. 3.9).

    Parameters
    ----------
    case : dict
        SPEC section 9 CASE (e.g. :func:`slipfit.ocp.cases.geyer_2006_case`, or
        :func:`case_from_fit`).  Its ``free`` parameters are fixed at their values: every point
        is a periodic gait of fixed parameters (an asymmetric moving-COP gait still frees its
        gait quantity, see :class:`~slipfit.ocp.solve.GaitProblem`).
    x, y : (name, values)
        Map quantities and their grid values: a parameter (``"k"``, ``"td_angle"``, ``"d"``,
        ...; ``"k.LEG"`` for one leg of an asymmetric gait; non-dimensional, angles in rad) or
        the case's gait quantity (``"apex_speed"``/``"energy"``).  Default: :func:`default_axes`.
    output : str or sequence of str
        Gait outputs to report per point (SPEC section 6, non-dimensional; per-leg outputs for
        ``leg``), and/or names of ``point_outputs``.
    scale : Scale, optional
        Subject scale of the SI columns when the case has none.
    point_outputs : mapping of str to PointOutput, optional
        Pseudo-outputs computed from each solved point (e.g. a fit error against data).
    leg : str, optional
        Leg of per-leg outputs (default the first leg).
    options : dict, optional
        :class:`slipfit.ocp.solve.SolveOptions` fields.
    cold_retry : bool or "auto"
        Re-solve a point that fails from its warm start from a cold start (forward-simulation
        guess, no homotopy): always (True), never (False), or only when no solved point lies within
        one grid step ("auto", the default: a point next to a solved one that fails from it is
        taken as outside the region of periodic gaits, which saves most of the time of a map).
        Serial march only (with ``workers`` a value other than "auto" is refused): the
        row-parallel mode cold-solves only its row seeds (and probes).
    time_budget_s : float, optional
        Start no solve after this many seconds (wall time); points not reached get status
        ``"skipped"``.  Each solve takes ~0.05 s (symmetric fixed pivot) to seconds
        (asymmetric moving-COP gaits).  Serial march only (refused with ``workers``).
    workers : int, optional
        None (default): one outward march over the whole grid in this process.  An int: the
        row-parallel continuation of :mod:`slipfit.ocp.map_rows` (each row of y marched along
        x from its own seed, rows re-seeded from their neighbours) on that many processes
        (1: in this process).  ``point_outputs`` must then pickle (module-level functions).
    stability : bool
        Add ``max_abs_eig`` (largest |eigenvalue| of the apex return map of a solved point) and
        ``stable`` (all |eigenvalue| < 1), :func:`slipfit.models.stability.return_map_eigenvalues`.
    progress : bool
        A tqdm progress bar on stderr (row-parallel mode).
    probe : int
        Row-parallel mode: 0 (default) continues only from each row's seed and its neighbours;
        N > 0 also cold-solves every N-th point of every N-th row that the continuation did not
        reach, to find islands of periodic gaits (other branches; costs time).

    Returns
    -------
    pandas.DataFrame
        One row per grid point: ``i``, ``j`` (grid indices), the two quantities (named as given),
        ``status`` (a solve status, or ``"skipped"``), ``solved`` (bool: verified periodic
        gait), ``message``, every output
        (non-dimensional; ``<output>_si`` in SI when a scale is known; NaN where not solved),
        ``apex_<field>`` (the periodic apex state: leg, dx, y, vx, cop_progress, cop_speed,
        theta_td), ``gait_value`` (apex speed or energy solved for), ``params`` (dict, the point's
        parameters), ``start`` (``"warm"``, ``"cold"``, or ``"warm+cold"`` when both failed),
        ``attempts`` (solves tried), ``iterations``, ``wall_s``.
        ``df.attrs`` holds ``x``, ``y``, ``outputs``, ``leg``, ``units`` (per output, non-dim and
        SI), ``case_point`` (the case's own (x, y)) and ``wall_s``.
    """
    t0 = time.perf_counter()
    mc = map_case(case)
    c = parse_case(mc)
    if c.gait_quantity is None:
        raise ValueError("the CASE needs apex_speed or energy for a solution map")
    if x is None or y is None:
        dx, dy = default_axes(c)
        x, y = x or dx, y or dy
    (xn, xv), (yn, yv) = x, y
    xv, yv = np.asarray(xv, dtype=float).ravel(), np.asarray(yv, dtype=float).ravel()
    if xn == yn:
        raise ValueError(f"the two map axes are both {xn!r}")
    for name, vals in ((xn, xv), (yn, yv)):
        check_axis(c, name)
        if vals.size == 0 or not np.all(np.isfinite(vals)):
            raise ValueError(f"map axis {name!r} needs finite values, got {vals.tolist()}")
    names = [output] if isinstance(output, str) else list(output)
    extra = dict(point_outputs or {})
    _check_outputs(names, extra)
    scale = c.scale if c.scale is not None else scale
    leg = leg or c.config.legs[0]
    if leg not in c.config.legs:
        raise ValueError(f"leg {leg!r} is not one of {list(c.config.legs)}")
    grid = {(i, j): point_params(c, {xn: xv[i], yn: yv[j]})
            for j in range(yv.size) for i in range(xv.size)}  # validates every point first

    x0, y0 = case_value(c, xn), case_value(c, yn)
    problem = GaitProblem(mc, options=options)  # invalid options: ValueError here, not in a worker
    attrs = {"x": xn, "y": yn, "leg": leg, "case_point": (x0, y0), "gait_quantity": c.gait_quantity,
             "gait_free": bool(problem.gait_free), "model": c.config.to_dict()}
    if workers is not None:
        if cold_retry != "auto" or time_budget_s is not None:
            raise ValueError(f"cold_retry = {cold_retry!r} and time_budget_s = {time_budget_s!r} "
                             f"are options of the serial march; the row-parallel mode (workers = "
                             f"{workers!r}) cold-solves only its row seeds and has no time budget")
        return _row_parallel(mc, (xn, xv), (yn, yv), x0, names, leg, scale, extra, options,
                             workers, stability, progress, t0, probe, attrs)
    u0, v0 = _grid_position(x0, xv), _grid_position(y0, yv)
    seed = problem.solve()
    solved: dict[tuple[float, float], Any] = {(u0, v0): seed} if seed.solved else {}
    order = _outward(xv.size, yv.size, u0, v0)
    deadline = t0 + time_budget_s if time_budget_s is not None else math.inf
    results = _march(problem, grid, order, solved, cold_retry, deadline=deadline)
    rows = [table_row(i, j, (xn, xv), (yn, yv), grid[(i, j)], results.get((i, j)), c.gait_quantity,
                      names, leg, scale, extra, time_budget_s=time_budget_s, stability=stability)
            for (i, j) in order]
    return map_frame(rows, names, extra, scale,
                     attrs={**attrs, "wall_s": time.perf_counter() - t0})


def _row_parallel(mc: dict, x: tuple[str, np.ndarray], y: tuple[str, np.ndarray], x0: float,
                  names: list[str], leg: str, scale: Scale | None,
                  extra: Mapping[str, PointOutput], options: Mapping[str, Any] | None,
                  workers: int, stability: bool, progress: bool, t0: float, probe: int,
                  attrs: dict[str, Any]) -> pd.DataFrame:
    """The ``workers`` mode of :func:`solution_map` (:mod:`slipfit.ocp.map_rows`)."""
    from .map_rows import RowTask, row_map

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r} must be a whole number >= 1")
    (xn, xv), (yn, yv) = x, y
    task = RowTask(case=mc, j=0, xn=xn, xv=tuple(map(float, xv)), yn=yn, yv=tuple(map(float, yv)),
                   x0=x0, names=tuple(names), leg=leg, scale=scale, extra=dict(extra),
                   options=dict(options) if options else None, stability=stability,
                   probe=int(probe))
    rows, facts = row_map(task, yv.size, workers, progress=progress)
    return map_frame(rows, names, extra, scale, attrs={
        **attrs, "workers": workers, "reseeded": facts["reseeded"],
        "wall_s": time.perf_counter() - t0})


def table_row(i: int, j: int, x: tuple[str, np.ndarray], y: tuple[str, np.ndarray],
              point: tuple[Params, float], attempt: tuple | None, gait_quantity: str,
              names: Sequence[str], leg: str, scale: Scale | None,
              extra: Mapping[str, PointOutput], *, time_budget_s: float | None = None,
              stability: bool = False, not_reached: bool = False) -> dict[str, Any]:
    """One row of the map's table: grid point (i, j) and its ``(result, start, attempts, wall_s)``
    (None: not attempted within the time budget).  ``stability``: add the apex return map's
    largest eigenvalue modulus ``max_abs_eig`` and ``stable`` (all |eigenvalue| < 1) of a solved
    point (:func:`slipfit.models.stability.return_map_eigenvalues`)."""
    (xn, xv), (yn, yv) = x, y
    params, gv = point
    if attempt is None:
        msg = ("not attempted: no solved point within reach of the continuation" if not_reached
               else f"not attempted: time budget of {time_budget_s:g} s spent")
        return {"i": i, "j": j, xn: float(xv[i]), yn: float(yv[j]),
                "status": NOT_REACHED if not_reached else SKIPPED,
                "solved": False, "gait_value": gv, "message": msg,
                "params": params.to_dict(), "attempts": 0, "wall_s": 0.0}
    res, start, attempts, wall = attempt
    row: dict[str, Any] = {"i": i, "j": j, xn: float(xv[i]), yn: float(yv[j]),
                           "status": str(res.status), "solved": bool(res.solved),
                           "message": res.message}
    apex: dict[str, Any] = {}
    if res.solved:
        row.update(_point_outputs(res, names, leg, scale, extra))
        apex = res.apex.to_dict()
        gv = res.apex.vx if gait_quantity == "apex_speed" else gv
    row.update({f"apex_{k}": apex.get(k) for k in APEX_COLUMNS})
    if stability:
        row.update(max_abs_eig=math.nan, stable=None)
        if res.solved:
            try:
                eig = return_map_eigenvalues(res.case.config, res.params, res.apex,
                                             method="auto", gait=res.gait)
                radius = float(np.max(np.abs(eig)))
                row.update(max_abs_eig=radius, stable=radius < 1)
            except RuntimeError as exc:  # a perturbed apex falls: no return map there
                row["message"] += f"; stability not computed ({exc})"
    row.update({"gait_value": gv, "params": res.params.to_dict(), "mesh": list(res.mesh),
                "start": start,
                "attempts": attempts, "iterations": res.iterations, "wall_s": wall})
    return row


def map_frame(rows: list[dict[str, Any]], names: Sequence[str], extra: Mapping[str, PointOutput],
              scale: Scale | None, attrs: Mapping[str, Any]) -> pd.DataFrame:
    """The map's DataFrame from :func:`table_row` rows, sorted by (j, i), with ``attrs``
    (plus ``outputs`` and ``units``)."""
    df = pd.DataFrame(rows).sort_values(["j", "i"], kind="stable").reset_index(drop=True)
    for name in names:  # columns exist even when no point solved
        if name not in df:
            df[name] = math.nan
    units = {n: ({"nondim": extra[n].unit, "si": extra[n].unit} if n in extra else
                 {"nondim": output_unit(n, False), "si": output_unit(n, True) if scale else None})
             for n in names}
    df.attrs.update({"outputs": list(names), "units": units, **attrs})
    return df
