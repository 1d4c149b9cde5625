"""Row-parallel continuation of a solution map (the ``workers`` mode of
:func:`slipfit.ocp.solution_map.solution_map`).

Each grid row (fixed y, e.g. ``td_angle``) is one task: a cold solve (forward-simulation guess,
homotopy fallback) at the x grid value nearest the case's own, then a march outward along x in
both directions, every point warm-started from the nearest solved one of the row (the same
:func:`~slipfit.ocp.solution_map._march` as the serial map, on a one-row grid).  Rows run on the
package's process pool (:func:`slipfit.ocp.pool.process_map`; ``workers=1``: in this process).

Re-seeding: a row's march can lose the branch (its seed is outside the region of periodic gaits,
or a warm start fails across a fold).  Every unsolved point whose neighbouring row (j - 1 or
j + 1) is solved at an x within one grid step is retried, warm-started from that neighbour's NLP
solution (shipped with its row's results; the same NLP, on the neighbour's mesh), and the row
marches on from every point solved so; a row is re-seeded again whenever a neighbour solves
points it has not tried (at most :data:`RESEED_ROUNDS` times), until no row has an untried
seed.  There is no barrier between rounds (:func:`_row_map`): a row is re-seeded as soon as its
own and its neighbours' first passes are in, while other rows still run; results are taken in
submission order, so the map does not depend on which worker finishes first.  Every point
reported solved is verified by re-simulation (:class:`~slipfit.ocp.solve.GaitProblem`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np

from slipfit.models.case import parse_case
from slipfit.models.units import Scale

from .pool import ProcessPool
from .solution_map import (NOT_REACHED, PointOutput, _grid_position, _march, _outward,
                           case_value, point_params, table_row)
from .solve import GaitProblem

#: Re-seeding tasks per row at most (see the module docstring); each is planned only when the
#: row has seeds it has not tried.
RESEED_ROUNDS = 100
#: Grid steps along a row a warm start may come from (2: a march steps over one failed point).
REACH = 2.0
#: IPOPT iteration cap of the warm (continuation) solves: a neighbour's solution converges in
#: a handful of iterations; a point outside the region of periodic gaits then fails fast.
#: Measured on a 16 x 16 builtin:geyer_2006 map (1 worker): solved points took 5 iterations
#: (median; 90 %: 7); the failed ones 29 (infeasible) to 60 and 60 % of the map's time.  A cap of
#: 12 made the map 1.6x faster (17.3 -> 10.6 s) and left 2 of 128 periodic points unsolved
#: from their neighbours (31 and 36 iterations).  The barrier parameter is monotone: IPOPT's
#: default adaptive rule (its quality-function search: extra solves of the KKT system in every
#: iteration) took 7 of the 11 ms of a 3-iteration warm solve; on the 40 x 40 map (1 worker,
#: interleaved runs) the map's CPU time went from 39.5-41.1 s to 37.1-37.7 s with the same 834
#: periodic points, the same iteration counts and re-seeding, |lambda| within 2e-7.
WARM_IPOPT = {"max_iter": 12, "mu_strategy": "monotone"}
#: Key of a solved row's NLP solution in :func:`solve_row`'s rows (a warm start shipped to the
#: neighbouring rows; taken out of the map's table by :func:`row_map`).
NLP_X = "_nlp_x"
#: Cold seeds tried per row (at the x nearest the case's, then at 1/4 and 3/4 of the row).
SEEDS_PER_ROW = 3


@dataclass(frozen=True)
class RowTask:
    """One grid row to solve (plain data: it pickles to a worker process).

    Attributes
    ----------
    case : dict
        The map's CASE (no free parameters).
    j : int
        Row index; ``y`` its value of quantity ``yn``.
    xn, xv : str, tuple of float
        The x quantity and its grid values.
    yn, yv : str, tuple of float
        The y quantity and all its grid values (the row's and its neighbours').
    x0 : float
        The case's own x value (the row's seed is the grid point nearest to it).
    names, leg, scale, extra : outputs of each point (see ``solution_map``)
    options : dict or None
        :class:`~slipfit.ocp.solve.SolveOptions` fields.
    todo : tuple of int or None
        The x indices to solve (None: the whole row, from a cold seed).
    seeds : tuple of (i, j_neighbour, x, mesh)
        Solved points of neighbouring rows to warm-start from (re-seeding tasks): their NLP
        solution ``x`` on ``mesh`` (intervals per phase: the same NLP, no new one to build).
    centre : (x, y, NLP solution, mesh) or None
        The case's own periodic gait at its (x, y) values: each row's seed is warm-started from
        its NLP solution first (a cold solve only when that fails).
    stability : bool
        Add the return-map eigenvalue columns.
    probe : int
        0: off.  N: in every N-th row, a cold solve at every N-th x index the march did not
        reach (islands of periodic gaits), marched from where it solves; the re-seeding tasks
        then carry an island to the other rows.
    """

    case: dict
    j: int
    xn: str
    xv: tuple
    yn: str
    yv: tuple
    x0: float
    names: tuple
    leg: str
    scale: Scale | None
    extra: Mapping[str, PointOutput] = field(default_factory=dict)
    options: Mapping[str, Any] | None = None
    todo: tuple | None = None
    seeds: tuple = ()
    centre: tuple | None = None
    probe: int = 0
    stability: bool = True


def solve_row(task: RowTask) -> list[dict[str, Any]]:
    """Solve one row (see the module docstring); returns its :func:`table_row` rows (only the
    ``todo`` points in a re-seeding task)."""
    c = parse_case(task.case)
    problem = GaitProblem(task.case, options=task.options)
    xv, yv = np.asarray(task.xv, float), np.asarray(task.yv, float)
    y = float(yv[task.j])
    grid = {(i, 0): point_params(c, {task.xn: xv[i], task.yn: y}) for i in range(xv.size)}
    solved: dict[tuple[float, float], Any] = {}
    results: dict[tuple[int, int], tuple] = {}
    if task.todo is None:
        i0 = int(round(_grid_position(task.x0, xv)))
        if task.centre is not None:  # warm from the case's own periodic gait
            cx, cy, x, mesh = task.centre
            cparams, _ = point_params(c, {task.xn: cx, task.yn: cy})
            t = time.perf_counter()
            seed = problem.solve(*grid[(i0, 0)], warm=problem.warm_vector(x, cparams, mesh),
                                 warm_duals=False)
            results[(i0, 0)] = (seed, "warm", 1, time.perf_counter() - t)
            if seed.solved:
                solved[(float(i0), 0.0)] = seed
        tries = [i0] + [i for i in (xv.size // 4, (3 * xv.size) // 4) if i != i0]
        for i in tries[:SEEDS_PER_ROW] if not solved else ():
            t = time.perf_counter()
            seed = problem.solve(*grid[(i, 0)])
            _, _, n0, w0 = results.get((i, 0), (None, None, 0, 0.0))
            results[(i, 0)] = (seed, "cold", n0 + 1, w0 + time.perf_counter() - t)
            if seed.solved:
                i0 = i
                solved[(float(i), 0.0)] = seed
                break
        order = [p for p in _outward(xv.size, 1, i0, 0.0) if p not in results]
    else:
        for i, jn, x, mesh in task.seeds:  # a neighbour row's solution, one row step away
            params, _ = point_params(c, {task.xn: xv[i], task.yn: float(yv[jn])})
            solved[(float(i), 1.0)] = problem.warm_vector(x, params, mesh)
        order = sorted(((i, 0) for i in task.todo),
                       key=lambda p: min((abs(p[0] - s[0]) for s in task.seeds), default=0))
    results.update(_march(problem, grid, order, solved, False, ipopt=WARM_IPOPT,
                          reach=1.0 if task.todo is not None else REACH))
    if task.todo is None and task.probe and task.j % task.probe == 0:
        results.update(_probe(problem, grid, results, task.probe))
    gq = c.gait_quantity or "apex_speed"
    rows = []
    points = range(xv.size) if task.todo is None else task.todo
    for i in points:
        if task.todo is not None and (i, 0) not in results:
            continue  # a re-seeding task reports only what it attempted
        att = results.get((i, 0))
        row = table_row(i, task.j, (task.xn, xv), (task.yn, yv), grid[(i, 0)], att, gq,
                        task.names, task.leg, task.scale, task.extra, stability=task.stability,
                        not_reached=True)
        if row["solved"]:  # the NLP solution, a warm start for the neighbouring rows
            row[NLP_X] = att[0].x
        rows.append(row)
    return rows


def _probe(problem: GaitProblem, grid: Mapping[tuple[int, int], tuple], results: dict,
           every: int) -> dict[tuple[int, int], tuple]:
    """Cold solves at every ``every``-th x index the row's march did not reach (islands of
    periodic gaits not connected to the seed's along this row), and a march from each that
    solves.  Returns the new attempts."""
    out: dict[tuple[int, int], tuple] = {}
    nx = len(grid)
    for i in range(0, nx, every):
        if (i, 0) in results or (i, 0) in out:
            continue
        t = time.perf_counter()
        res = problem.solve(*grid[(i, 0)], homotopy=False)
        out[(i, 0)] = (res, "probe", 1, time.perf_counter() - t)
        if res.solved:
            order = [p for p in _outward(nx, 1, i, 0.0) if p not in results and p not in out]
            out.update(_march(problem, grid, order, {(float(i), 0.0): res}, False,
                              ipopt=WARM_IPOPT, reach=REACH))
    return out


def _row_seeds(table: Mapping[tuple[int, int], dict], xs: Mapping[tuple[int, int], Any],
               nx: int, ny: int, j: int,
               tried: set[tuple[int, int, int]]) -> tuple[tuple, tuple] | None:
    """Row j's (unsolved x indices, seeds from its neighbouring rows not tried before), or None
    when it has no unsolved point or no new seed; ``xs``: the NLP solution of each solved point."""
    todo = tuple(i for i in range(nx) if not table[(i, j)]["solved"])
    if not todo:
        return None
    seeds = []
    for jn in (j - 1, j + 1):
        if not 0 <= jn < ny:
            continue
        for i in range(nx):
            r = table[(i, jn)]
            near = any(abs(i - t) <= 1 for t in todo)
            if r["solved"] and near and (i, jn, j) not in tried:
                seeds.append((i, jn, xs[(i, jn)], r["mesh"]))
    return (todo, tuple(seeds)) if seeds else None


def row_map(task0: RowTask, ny: int, workers: int, *,
            progress: bool = True) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """All rows of the map from the template ``task0`` (its ``j`` is ignored), on one process
    pool of ``workers`` kept for every task (1: in this process).

    Returns the table rows (one per grid point) and run facts (``reseeded``: points solved by
    each re-seeding task, in the order they were taken).
    """

    if workers == 1:
        return _row_map(_centred(task0), ny, _Serial(), progress)
    with ProcessPool(min(workers, ny)) as pool:
        pool.start(_warm_up)  # the workers import while this process solves the centre
        return _row_map(_centred(task0), ny, pool, progress)


def _warm_up(_: Any) -> None:
    """A worker's first task: its imports are done by unpickling this function."""


def _centred(task: RowTask) -> RowTask:
    """``task`` with the case's own periodic gait as ``centre`` (when it solves)."""
    c = parse_case(task.case)
    res = GaitProblem(task.case, options=task.options).solve()
    if not res.solved:
        return task
    return replace(task, centre=(task.x0, case_value(c, task.yn), res.x, list(res.mesh)))


class _Serial:
    """:class:`~slipfit.ocp.pool.ProcessPool`'s ``submit`` in this process (run when its result
    is asked for)."""

    def submit(self, fn, item):
        return _Deferred(fn, item)


class _Deferred:
    def __init__(self, fn, item):
        self.fn, self.item = fn, item

    def result(self):
        return self.fn(self.item)


def _row_map(task0: RowTask, ny: int, pool: Any,
             progress: bool) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Every row's first pass is submitted at once; results are taken in submission order (so
    the run does not depend on which worker finishes first), and after each one every row next
    to it whose own and neighbours' first passes are in, and that has no task in flight, is
    re-seeded from the neighbours' solved points it has not tried (a new task at the end of the
    queue).  No barrier between rounds: re-seeding overlaps the first pass and other rows'
    re-seeding.  Ends when no task is in flight and no row has an untried seed."""
    from collections import deque

    from tqdm.auto import tqdm

    nx = len(task0.xv)
    table: dict[tuple[int, int], dict] = {}
    xs: dict[tuple[int, int], np.ndarray | None] = {}  # NLP solutions (kept out of the table)
    facts: dict[str, Any] = {"reseeded": []}
    tried: set[tuple[int, int, int]] = set()
    first_done: set[int] = set()
    in_flight: dict[int, int] = {}
    n_reseeds = [0] * ny
    queue: deque = deque()

    def submit(task: RowTask) -> None:
        queue.append((task, pool.submit(solve_row, task)))
        in_flight[task.j] = in_flight.get(task.j, 0) + 1

    def eligible(j: int) -> bool:
        return (0 <= j < ny and j in first_done and not in_flight.get(j)
                and n_reseeds[j] < RESEED_ROUNDS
                and all(jn in first_done for jn in (j - 1, j + 1) if 0 <= jn < ny))

    for j in range(ny):
        submit(replace(task0, j=j))
    with tqdm(total=nx * ny, desc="map rows", unit="pt", disable=not progress) as bar:
        while queue:
            task, fut = queue.popleft()
            try:
                rows = fut.result()
            except Exception as exc:  # the task raised, its worker was lost, or unpicklable
                raise RuntimeError(f"map row {task.j} failed in its worker: "
                                   f"{type(exc).__name__}: {exc}") from exc
            in_flight[task.j] -= 1
            if task.todo is None:
                for r in rows:
                    xs[(r["i"], r["j"])] = r.pop(NLP_X, None)
                    table[(r["i"], r["j"])] = r
                first_done.add(task.j)
                bar.update(len(rows))
            else:
                facts["reseeded"].append(_merge_reseed(table, xs, rows))
            bar.set_postfix_str(f"solved {sum(r['solved'] for r in table.values())}, "
                                f"re-seeds {len(facts['reseeded'])}")
            for j in (task.j - 1, task.j, task.j + 1):
                if not eligible(j):
                    continue
                plan = _row_seeds(table, xs, nx, ny, j, tried)
                if plan is None:
                    continue
                todo, seeds = plan
                tried.update((sd[0], sd[1], j) for sd in seeds)
                n_reseeds[j] += 1
                submit(replace(task0, j=j, todo=todo, seeds=seeds))
    return [table[(i, j)] for j in range(ny) for i in range(nx)], facts


def _merge_reseed(table: dict[tuple[int, int], dict], xs: dict[tuple[int, int], Any],
                  rows: list[dict[str, Any]]) -> int:
    """Enter a re-seeding task's rows (a point newly solved, or attempted for the first time,
    replaces its entry; otherwise only its attempts and time add up); returns the points it
    solved."""
    new = 0
    for r in rows:
        x = r.pop(NLP_X, None)
        old = table[(r["i"], r["j"])]
        if r["solved"] or old["status"] == NOT_REACHED:
            r["start"] = "reseed"
            r["attempts"] += old.get("attempts", 0)
            r["wall_s"] += old.get("wall_s", 0.0)
            table[(r["i"], r["j"])] = r
            xs[(r["i"], r["j"])] = x
            new += int(r["solved"])
        else:
            old["attempts"] = old.get("attempts", 0) + r.get("attempts", 0)
            old["wall_s"] = old.get("wall_s", 0.0) + r.get("wall_s", 0.0)
    return new
