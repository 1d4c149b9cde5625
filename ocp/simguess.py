"""Initial guesses from forward simulations (and the search for a start that walks)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from slipfit.models.case import ApexState
from slipfit.models.params import ModelConfig, Params
from slipfit.models.simulate import Gait, apex_energy_vx, simulate

from . import atlas
from .guess import GaitGuess, PhaseGuess
from .phases import PhasePlan


def _window_phase(gait: Gait, t: float):
    for ph in gait.phases:
        t0, t1 = ph.span
        if t0 - 1e-12 <= t <= t1 + 1e-12:
            return ph
    return gait.phases[-1] if t > gait.phases[-1].span[1] else gait.phases[0]


def _rows(law, sp, a: dict, legs) -> tuple[np.ndarray, np.ndarray]:
    """The NLP states (n, m) and algebraic COPs (na, m) of stance ``legs`` from
    ``Phase.at_many`` samples ``a`` of the simulated phase ``sp``."""
    rows = [a["xd"][:4]]
    for leg in legs if law.is_differential else ():
        j = sp.legs.index(leg)
        known = {"cop_progress": a["cop"][j] - sp.p_td[leg], "cop_speed": a["cop_speed"][j]}
        rows += [known[n][None, :] for n in law.states]
    cops = [a["cop"][sp.legs.index(leg)] for leg in legs] if law.is_algebraic else []
    return np.vstack(rows), np.vstack(cops) if cops else np.zeros((0, a["xd"].shape[1]))


def _sample(gait: Gait, ts: np.ndarray, legs, law) -> tuple[np.ndarray, np.ndarray]:
    """States (m, n) and algebraic COPs (m, na) at the times ``ts``, grouped by the simulated
    phase holding each time: one dense call per phase."""
    ts = np.atleast_1d(np.asarray(ts, dtype=float))
    which = np.array([gait.phases.index(_window_phase(gait, float(t))) for t in ts])
    X = Z = None
    for p in np.unique(which):
        idx = np.flatnonzero(which == p)
        sp = gait.phases[p]
        x, z = _rows(law, sp, sp.at_many(ts[idx]), legs)
        if X is None:
            X, Z = np.zeros((ts.size, x.shape[0])), np.zeros((ts.size, z.shape[0]))
        X[idx], Z[idx] = x.T, z.T
    return X, Z


def guess_from_gait(gait: Gait, plan: PhasePlan) -> GaitGuess:
    """Sample a simulated gait on the NLP's phase plan (the gait must cover the horizon): the
    states of the gait's COP law (its record says which) and the algebraic COPs."""
    law = gait.config.cop_law
    evs = [e for e in gait.events if e["t"] > 1e-12]
    times, i = [], 0
    for ph in plan.phases:
        leg = plan.stances[ph.event_stance].leg
        while i < len(evs) and not (evs[i]["kind"] == ph.end_event and evs[i]["leg"] == leg):
            i += 1
        if i == len(evs):
            raise ValueError(f"the simulation has no {ph.end_event} of {leg} for phase {ph.index}")
        times.append(evs[i]["t"])
        i += 1
    starts = [0.0] + times[:-1]
    p_td, theta_td = {}, {}
    phases = []
    for ph, t0, t1 in zip(plan.phases, starts, times):
        mid = _window_phase(gait, 0.5 * (t0 + t1))
        legs = [plan.stances[s].leg for s in ph.stances]
        for s, leg in zip(ph.stances, legs):
            p_td.setdefault(s, mid.p_td[leg])
            theta_td.setdefault(s, mid.theta_td[leg])

        def sample(ts, legs=legs, t0=t0, t1=t1):
            return _sample(gait, np.clip(ts, t0, t1), legs, law)

        phases.append(PhaseGuess(t0, t1 - t0, sample))
    a0 = gait.apexes[0]
    return GaitGuess(phases, p_td, theta_td, a0.y, a0.vx, tuple(getattr(a0, n) for n in law.states))


def start_apex(config: ModelConfig, params: Params, leg: str, y: float, *, dx: float = 0.0,
               apex_speed: float | None = None, energy: float | None = None,
               apex: ApexState | None = None) -> ApexState | None:
    """An apex state at height ``y`` with the given speed or energy (None if E is too low)."""
    th = config.touchdown_law.guess_angle(params.leg(leg))
    if apex is not None and apex.theta_td is not None:
        th = apex.theta_td
    cop = config.cop_law
    states = {"cop_progress": 0.0, "cop_speed": 0.0}
    if cop.is_differential:
        states.update(zip(cop.states, cop.touchdown_states(params.leg(leg))) if apex is None else
                      {n: getattr(apex, n) for n in cop.states})
    if apex_speed is not None:
        vx = apex_speed
    else:
        try:
            vx = apex_energy_vx(config, params, leg, dx, y, energy)
        except (ValueError, TypeError):
            return None
    if not (vx > 0 and math.isfinite(vx)):
        return None
    return ApexState(leg, dx, y, vx, states["cop_progress"], states["cop_speed"], th)


def find_walking_start(config: ModelConfig, params: Params, steps: int, *, leg: str,
                       apex_speed: float | None, energy: float | None,
                       apex: ApexState | None = None, n_scan: int = 24,
                       use_atlas: bool = False) -> tuple[Gait | None, str, str]:
    """A forward simulation that walks ``steps`` steps: from the given apex; else (``use_atlas``)
    from the apex of one of the nearest walking gaits of the atlas (:mod:`slipfit.ocp.atlas`)
    with these parameters; else the least non-periodic start of a scan of the apex height.
    Returns ``(gait or None, report, source)``, source ``"apex"``, ``"atlas"`` or ``"scan"``."""
    tried = []
    if apex is not None:
        g = simulate(config, params, apex, steps, check_recording=False)
        if g.ok:
            return g, "initial guess: simulation from the given apex", "apex"
        tried.append(f"given apex: {g.status}")
    note = ""
    if apex is None and use_atlas:
        quantity, value = ("apex_speed", apex_speed) if apex_speed is not None else ("energy", energy)
        near = atlas.nearest(config, params, leg, quantity, value)
        for gait, dist in near:
            a = atlas.start_apex(gait, config, leg, quantity, value, params)
            g = simulate(config, params, a, steps, check_recording=False) if a is not None else None
            if g is not None and g.ok:
                return g, (f"initial guess: simulation from the apex of the nearest walking atlas "
                           f"gait (distance {dist:.2f}, {Path(gait.source).name})"), "atlas"
        note = (f" (the {len(near)} nearest atlas gaits did not walk with these parameters)"
                if near else f" (the atlas has no gait of {atlas.structure_name(config)})")
    td = config.touchdown_law
    th = td.guess_angle(params.leg(leg)) if apex is None or apex.theta_td is None else apex.theta_td
    y_lo = td.lowest_apex(th)
    dx0 = apex.dx if apex is not None else 0.0
    best, best_res = None, math.inf
    for y in np.linspace(y_lo, 0.9995, n_scan):
        a = start_apex(config, params, leg, float(y), dx=dx0, apex_speed=apex_speed, energy=energy, apex=apex)
        if a is None:
            continue
        g = simulate(config, params, a, steps, check_recording=False)
        if not g.ok:
            continue
        res = _step_residual(g, steps)
        if res < best_res:
            best, best_res = g, res
    if best is None:
        return None, ("no walking start found: " + "; ".join(tried or ["every apex height of the scan "
                                                                      "fell"]) + note), "scan"
    return best, (f"initial guess: simulation from the apex-height scan (y = {best.apexes[0].y:.4f}, "
                  f"periodicity residual {best_res:.2e})" + note), "scan"


def _step_residual(g: Gait, steps: int) -> float:
    a, b = g.apexes[0], g.apexes[steps]
    return max(abs(a.dx - b.dx), abs(a.y - b.y), abs(a.vx - b.vx))
