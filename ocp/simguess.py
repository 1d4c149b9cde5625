"""Initial guesses from forward simulations (and the search for a start that walks)."""
from __future__ import annotations

import math

import numpy as np

from slipfit.models.case import ApexState
from slipfit.models.params import ModelConfig, Params
from slipfit.models.simulate import Gait, apex_energy_vx, simulate

from .guess import GaitGuess, PhaseGuess
from .phases import PhasePlan


def _window_phase(gait: Gait, t: float):
    for ph in gait.phases:
        t0, t1 = ph.span
        if t0 - 1e-12 <= t <= t1 + 1e-12:
            return ph
    return gait.phases[-1] if t > gait.phases[-1].span[1] else gait.phases[0]


def _rows(law, sp, a: dict, legs, differential: bool) -> np.ndarray:
    """Guess rows (n, m) from ``Phase.at_many`` samples: the NLP states, or the algebraic COPs."""
    if not differential:
        return np.vstack([a["cop"][sp.legs.index(leg)] for leg in legs])
    rows = [a["xd"][:4]]
    for leg in legs if law.is_differential else ():
        j = sp.legs.index(leg)
        known = {"cop_progress": a["cop"][j] - sp.p_td[leg], "cop_speed": a["cop_speed"][j]}
        rows += [known[n][None, :] for n in law.states]
    return np.vstack(rows)


def _sample(gait: Gait, ts: np.ndarray, rows) -> np.ndarray:
    """``rows(phase, samples)`` at the times ``ts``, grouped by the simulated phase holding each
    time (one dense call per phase); returns (len(ts), n)."""
    ts = np.atleast_1d(np.asarray(ts, dtype=float))
    which = [gait.phases.index(_window_phase(gait, float(t))) for t in ts]
    out = None
    for p in sorted(set(which)):
        idx = np.flatnonzero(np.array(which) == p)
        sp = gait.phases[p]
        block = rows(sp, sp.at_many(ts[idx]))
        if out is None:
            out = np.zeros((ts.size, block.shape[0]))
        out[idx] = block.T
    return out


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

        def state(t, legs=legs, ph=ph, t0=t0, t1=t1):
            sp = _window_phase(gait, min(max(t, t0), t1))
            a = sp.at(t)
            xd = list(a["xd"][:4])
            for leg in legs if law.is_differential else ():
                j = sp.legs.index(leg)
                known = {"cop_progress": a["cop"][j] - sp.p_td[leg], "cop_speed": a["cop_speed"][j]}
                xd += [known[n] for n in law.states]
            return np.array(xd)

        def alg(t, legs=legs, t0=t0, t1=t1):
            if not law.is_algebraic:
                return np.zeros(0)
            sp = _window_phase(gait, min(max(t, t0), t1))
            a = sp.at(t)
            return np.array([a["cop"][sp.legs.index(leg)] for leg in legs])

        def states(ts, legs=legs, t0=t0, t1=t1):
            return _sample(gait, np.clip(ts, t0, t1), lambda sp, a: _rows(law, sp, a, legs, True))

        def algs(ts, legs=legs, t0=t0, t1=t1):
            if not law.is_algebraic:
                return np.zeros((np.size(ts), 0))
            return _sample(gait, np.clip(ts, t0, t1), lambda sp, a: _rows(law, sp, a, legs, False))

        phases.append(PhaseGuess(t0, t1 - t0, state, alg, states, algs))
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


#: The report of :func:`find_walking_start` when the given apex walks.
GIVEN_APEX = "initial guess: simulation from the given apex"


def find_walking_start(config: ModelConfig, params: Params, steps: int, *, leg: str,
                       apex_speed: float | None, energy: float | None,
                       apex: ApexState | None = None, n_scan: int = 24) -> tuple[Gait | None, str]:
    """Simulate from the given apex or scan the apex height for a start that walks ``steps`` steps,
    choosing the least non-periodic one.  Returns ``(gait or None, report)``."""
    tried = []
    if apex is not None:
        g = simulate(config, params, apex, steps)
        if g.ok:
            return g, GIVEN_APEX
        tried.append(f"given apex: {g.status}")
    td = config.touchdown_law
    th = td.guess_angle(params.leg(leg)) if apex is None or apex.theta_td is None else apex.theta_td
    y_lo = td.lowest_apex(th)
    dx0 = apex.dx if apex is not None else 0.0
    best, best_res = None, math.inf
    for y in np.linspace(y_lo, 0.9995, n_scan):
        a = start_apex(config, params, leg, float(y), dx=dx0, apex_speed=apex_speed, energy=energy, apex=apex)
        if a is None:
            continue
        g = simulate(config, params, a, steps)
        if not g.ok:
            continue
        res = _step_residual(g, steps)
        if res < best_res:
            best, best_res = g, res
    if best is None:
        return None, "no walking start found: " + "; ".join(tried or ["every apex height of the scan fell"])
    return best, f"initial guess: simulation from the apex-height scan (y = {best.apexes[0].y:.4f}, " \
                  f"periodicity residual {best_res:.2e})"


def _step_residual(g: Gait, steps: int) -> float:
    a, b = g.apexes[0], g.apexes[steps]
    return max(abs(a.dx - b.dx), abs(a.y - b.y), abs(a.vx - b.vx))
