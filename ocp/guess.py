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
    state: Callable[[float], np.ndarray]
    alg: Callable[[float], np.ndarray]


@dataclass
class GaitGuess:
    """A whole-horizon guess: phases in plan order and the contact constants per stance name."""

    phases: list[PhaseGuess]
    p_td: dict[str, float]
    theta_td: dict[str, float]
    apex_y: float
    apex_vx: float
    apex_law: tuple[float, float] = (0.0, 0.0)


def initial_point(nlp, guess: GaitGuess, params: Params) -> np.ndarray:
    """Fill the NLP's decision vector from ``guess`` (free parameters at their given values)."""
    x0 = np.zeros(nlp.x.numel())
    colloc = nlp.colloc
    for (name, leg) in nlp.free:
        x0[nlp.block(f"param:{name}.{leg}")] = params.get(name, leg)
    for i, ph in enumerate(guess.phases):
        x0[nlp.block(f"T{i}")] = ph.T
        info = nlp.phase_sizes[i]
        N, nd, na, K = info["N"], info["nd"], info["na"], colloc.degree
        h = ph.T / N
        X = np.concatenate([ph.state(ph.t0 + h * (k + 1)) for k in range(N)])
        Xc = np.concatenate([ph.state(ph.t0 + h * (k + colloc.tau[j])) for k in range(N) for j in range(1, K + 1)])
        x0[nlp.block(f"ph{i}:X")] = X
        x0[nlp.block(f"ph{i}:Xc")] = Xc
        if na:
            x0[nlp.block(f"ph{i}:Z")] = np.concatenate([ph.alg(ph.t0 + h * (k + 1)) for k in range(N)])
            x0[nlp.block(f"ph{i}:Zc")] = np.concatenate(
                [ph.alg(ph.t0 + h * (k + colloc.tau[j])) for k in range(N) for j in range(1, K + 1)])
    if nlp.has_block("ph0:z0"):
        x0[nlp.block("ph0:z0")] = guess.phases[0].alg(guess.phases[0].t0)
    x0[nlp.block("apex:y")] = guess.apex_y
    x0[nlp.block("apex:vx")] = guess.apex_vx
    if nlp.has_block("apex:law"):
        x0[nlp.block("apex:law")] = guess.apex_law
    for s, v in guess.p_td.items():
        if nlp.has_block(f"p_td:{s}"):
            x0[nlp.block(f"p_td:{s}")] = v
    for s, v in guess.theta_td.items():
        if nlp.has_block(f"theta_td:{s}"):
            x0[nlp.block(f"theta_td:{s}")] = v
    return np.clip(x0, nlp.lbx, nlp.ubx)
