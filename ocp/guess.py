"""Initial guesses of the gait NLP: sampled from a trajectory, interpolated, or from a solution."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from slipfit.models.params import Params


@dataclass
class PhaseGuess:
    """One phase of a guess trajectory: start time, duration, and the states as functions of t."""

    t0: float
    T: float
    sample: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    """times (m,) -> (states (m, n), algebraic COPs (m, na))."""


@dataclass
class GaitGuess:
    """A whole-horizon guess: phases in plan order and the contact constants per stance name."""

    phases: list[PhaseGuess]
    p_td: dict[str, float]
    theta_td: dict[str, float]
    apex_y: float
    apex_vx: float
    apex_law: tuple[float, ...] = ()


def initial_point(nlp, guess: GaitGuess, params: Params) -> np.ndarray:
    """Fill the NLP's decision vector from ``guess`` (free parameters at their given values)."""
    x0 = np.zeros(nlp.x.numel())
    lay = nlp.layout
    colloc = nlp.colloc
    for (name, leg) in nlp.free:
        x0[lay.param(name, leg)] = params.get(name, leg)
    for i, ph in enumerate(guess.phases):
        x0[lay.duration(i)] = ph.T
        pb = lay.phase(i)
        N, K = pb.N, colloc.degree
        h = ph.T / N
        t_nodes = ph.t0 + h * np.arange(1, N + 1)
        t_colloc = np.array([ph.t0 + h * (k + colloc.tau[j]) for k in range(N) for j in range(1, K + 1)])
        X, Z = ph.sample(np.concatenate([t_nodes, t_colloc]))  # one dense call per phase
        x0[pb.X], x0[pb.Xc] = X[:N].ravel(), X[N:].ravel()
        if pb.na:
            x0[pb.Z], x0[pb.Zc] = Z[:N].ravel(), Z[N:].ravel()
    if lay.first_cop is not None:
        x0[lay.first_cop] = guess.phases[0].sample([guess.phases[0].t0])[1][0]
    x0[lay.apex_y] = guess.apex_y
    x0[lay.apex_vx] = guess.apex_vx
    if lay.apex_law is not None:
        x0[lay.apex_law] = guess.apex_law
    for s, v in guess.p_td.items():
        if lay.p_td(s) is not None:
            x0[lay.p_td(s)] = v
    for s, v in guess.theta_td.items():
        if lay.theta_td(s) is not None:
            x0[lay.theta_td(s)] = v
    return np.clip(x0, nlp.lbx, nlp.ubx)
