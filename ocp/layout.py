"""Where things live in a gait NLP's decision vector x, parameter vector p and constraints g.

:class:`NLPBuilder` collects variables, parameters and named constraint groups while the NLP is
transcribed; :class:`VariableLayout` is the typed result every user of a built NLP reads
(initial guesses, warm starts, sensitivities, objective parameters) instead of building block
names by hand:

- ``layout.param("k", "MP")``: slice of a free model parameter in x;
- ``layout.apex_vx``, ``layout.apex_y``, ``layout.apex_law``: the first apex's unknowns;
- ``layout.duration(i)``, ``layout.phase(i)``: a phase's duration and its state blocks;
- ``layout.p_td(stance)``, ``layout.theta_td(stance)``: a contact's touchdown unknowns;
- ``layout.p_slice(ParamKey.hook(key))``: an objective parameter's entries in p.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Hashable, NamedTuple

import casadi as ca
import numpy as np


class Block(NamedTuple):
    """A named block of decision variables ``x[start:stop]``."""

    name: str
    start: int
    stop: int


class Group(NamedTuple):
    """A named group of constraints ``g[start:stop]``, ``kind`` "eq" or "ineq"."""

    name: str
    start: int
    stop: int
    kind: str


@dataclass(frozen=True)
class ParamKey:
    """Key of one entry (or vector) of the NLP parameter vector p.

    ``kind``: ``"param"`` (a fixed model parameter), ``"given"`` (the given value of a free one,
    for the keep-close term), ``"gait"`` (the fixed or reference gait quantity), ``"data"`` (a
    leg's COP-law data field, e.g. a measured profile), ``"hook"`` (an objective parameter, ``name``
    any hashable key chosen by the objective).
    """

    kind: str
    name: Hashable
    leg: str | None = None

    @classmethod
    def hook(cls, key: Hashable) -> "ParamKey":
        return cls("hook", key)

    def label(self) -> str:
        """Human-readable name, e.g. ``param:k.MP``, ``gait:apex_speed``, ``hook:fit:targets``."""
        name = ":".join(map(str, self.name)) if isinstance(self.name, tuple) else str(self.name)
        return f"{self.kind}:{name}" + (f".{self.leg}" if self.leg else "")


@dataclass(frozen=True)
class PhaseBlocks:
    """Decision variables of one phase: mesh-node states ``X`` (N x nd), collocation states
    ``Xc`` (N K x nd), algebraic ``Z``/``Zc`` (empty slices without algebraic states)."""

    index: int
    N: int
    nd: int
    na: int
    X: slice
    Xc: slice
    Z: slice
    Zc: slice


class VariableLayout:
    """Typed layout of a built NLP (see the module docstring)."""

    def __init__(self, x_blocks: list[Block], p_entries: list[tuple[ParamKey, int, int]],
                 groups: list[Group], phases: list[PhaseBlocks]) -> None:
        self.x_blocks = list(x_blocks)
        self.p_entries = list(p_entries)
        self.groups = list(groups)
        self.phases = list(phases)
        self._x = {b.name: slice(b.start, b.stop) for b in self.x_blocks}
        self._p = {k: slice(s, s + n) for k, s, n in self.p_entries}

    # -- x --------------------------------------------------------------------------------
    def block(self, name: str) -> slice:
        """Slice of the x block called ``name`` (KeyError if there is none)."""
        return self._x[name]

    def has_block(self, name: str) -> bool:
        return name in self._x

    def param(self, name: str, leg: str) -> slice:
        """Slice of free model parameter ``name`` of ``leg`` in x (KeyError when it is fixed;
        a symmetric gait's parameters live under the first leg)."""
        return self._x[f"param:{name}.{leg}"]

    def has_param(self, name: str, leg: str) -> bool:
        return f"param:{name}.{leg}" in self._x

    @property
    def apex_y(self) -> slice:
        return self._x["apex:y"]

    @property
    def apex_vx(self) -> slice:
        """Slice of the apex speed (COM speed at the first apex) in x."""
        return self._x["apex:vx"]

    @property
    def apex_law(self) -> slice | None:
        """The COP law's own states at the first apex (differential laws), else None."""
        return self._x.get("apex:law")

    @property
    def first_cop(self) -> slice | None:
        """The algebraic COP at the first apex (algebraic laws), else None."""
        return self._x.get("ph0:z0")

    def duration(self, i: int) -> slice:
        return self._x[f"T{i}"]

    def phase(self, i: int) -> PhaseBlocks:
        return self.phases[i]

    def p_td(self, stance: str) -> slice | None:
        """COP at touchdown of contact ``stance`` (e.g. "R0"), None if not a variable."""
        return self._x.get(f"p_td:{stance}")

    def theta_td(self, stance: str) -> slice | None:
        """Touchdown angle of contact ``stance`` when it is a variable (state-dependent laws)."""
        return self._x.get(f"theta_td:{stance}")

    # -- p --------------------------------------------------------------------------------
    def p_slice(self, key: ParamKey) -> slice:
        return self._p[key]

    def has_p(self, key: ParamKey) -> bool:
        return key in self._p

    @property
    def p_names(self) -> list[str]:
        """Labels of every entry of p (``name[i]`` for vector entries)."""
        out: list[str] = []
        for k, _, n in self.p_entries:
            lab = k.label()
            out += [lab] if n == 1 else [f"{lab}[{i}]" for i in range(n)]
        return out


class NLPBuilder:
    """Bookkeeping of decision variables, parameters and named constraint groups."""

    def __init__(self) -> None:
        self.x: list[ca.SX] = []
        self.lbx: list[float] = []
        self.ubx: list[float] = []
        self.xblocks: list[Block] = []
        self.p: list[ca.SX] = []
        self.p_entries: list[tuple[ParamKey, int, int]] = []
        self.g: list[ca.SX] = []
        self.lbg: list[float] = []
        self.ubg: list[float] = []
        self.groups: list[Group] = []
        self.phases: list[PhaseBlocks] = []
        self._nx = 0
        self._np = 0
        self._ng = 0

    def var(self, name: str, n: int = 1, lb: float = -ca.inf, ub: float = ca.inf) -> ca.SX:
        v = ca.SX.sym(name, n)
        self.x.append(v)
        self.lbx += [lb] * n
        self.ubx += [ub] * n
        self.xblocks.append(Block(name, self._nx, self._nx + n))
        self._nx += n
        return v

    def slice(self, name: str) -> slice:
        """Slice of the x block ``name`` declared so far (an empty slice if there is none)."""
        for b in self.xblocks:
            if b.name == name:
                return slice(b.start, b.stop)
        return slice(self._nx, self._nx)

    def par(self, key: ParamKey, n: int = 1) -> ca.SX:
        v = ca.SX.sym(key.label(), n)
        self.p.append(v)
        self.p_entries.append((key, self._np, n))
        self._np += n
        return v

    def constrain(self, group: str, expr, lb=0.0, ub=0.0) -> None:
        expr = ca.vec(ca.SX(expr) if not isinstance(expr, ca.SX) else expr)
        n = expr.numel()
        if n == 0:
            return
        kind = "eq" if (np.all(np.asarray(lb) == np.asarray(ub))) else "ineq"
        self.g.append(expr)
        self.lbg += list(np.broadcast_to(lb, (n,)).astype(float))
        self.ubg += list(np.broadcast_to(ub, (n,)).astype(float))
        last = self.groups[-1] if self.groups else None
        if last is not None and last.name == group and last.kind == kind and last.stop == self._ng:
            self.groups[-1] = Group(group, last.start, self._ng + n, kind)
        else:
            self.groups.append(Group(group, self._ng, self._ng + n, kind))
        self._ng += n

    def layout(self) -> VariableLayout:
        return VariableLayout(self.xblocks, self.p_entries, self.groups, self.phases)
