"""The phase plan of one step (symmetric gait) or two steps (asymmetric gait, thesis Alg. 4).

A *stance* is one ground contact of one leg; a *phase* is a stretch with a fixed set of stance
legs that ends at an event (SPEC section 3)::

    apex on a -> SS(a) -> TD b -> DS(a, b) -> LO a -> SS(b) -> apex on b   [-> step 2 mirrored]
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Stance:
    """One contact: ``name`` like "R0", ``leg``, and the ``step`` in which it touched down
    (0: the contact that is already on the ground at the first apex)."""

    name: str
    leg: str
    step: int


@dataclass(frozen=True)
class Phase:
    """One phase: its stance contacts (trailing first), step number (1-based) and end event."""

    index: int
    kind: str  # "SS" or "DS"
    stances: tuple[str, ...]
    step: int
    end_event: str  # "TD", "LO" or "APEX"
    event_stance: str

    def label(self, stances: dict[str, Stance]) -> str:
        legs = "+".join(stances[s].leg for s in self.stances)
        return f"{self.kind} {legs}, step {self.step}"


@dataclass(frozen=True)
class PhasePlan:
    """Stances and phases of the NLP horizon, and which final stance maps back onto the first."""

    stances: dict[str, Stance]
    phases: tuple[Phase, ...]
    first: str
    last: str

    @property
    def n_steps(self) -> int:
        return self.phases[-1].step


def phase_plan(legs: tuple[str, str], symmetric: bool, first_leg: str | None = None) -> PhasePlan:
    """Phase plan starting at the apex on ``first_leg`` (default ``legs[0]``)."""
    a = first_leg or legs[0]
    b = legs[1] if a == legs[0] else legs[0]
    st = {f"{a}0": Stance(f"{a}0", a, 0), f"{b}1": Stance(f"{b}1", b, 1)}
    ph = [
        Phase(0, "SS", (f"{a}0",), 1, "TD", f"{b}1"),
        Phase(1, "DS", (f"{a}0", f"{b}1"), 1, "LO", f"{a}0"),
        Phase(2, "SS", (f"{b}1",), 1, "APEX", f"{b}1"),
    ]
    last = f"{b}1"
    if not symmetric:
        st[f"{a}2"] = Stance(f"{a}2", a, 2)
        ph += [
            Phase(3, "SS", (f"{b}1",), 2, "TD", f"{a}2"),
            Phase(4, "DS", (f"{b}1", f"{a}2"), 2, "LO", f"{b}1"),
            Phase(5, "SS", (f"{a}2",), 2, "APEX", f"{a}2"),
        ]
        last = f"{a}2"
    return PhasePlan(st, tuple(ph), f"{a}0", last)
