"""Status values of every result the package returns (one enum for all layers).

:class:`Status` is a ``str`` enum: a member equals its value (``Status.SOLVED == "solved"``),
formats and serialises to JSON as the value, so results written before this enum read the same.

SPEC section 9 defines the RESULT statuses :data:`SPEC_STATUSES`.  The others are not in the SPEC:

- ``simulated``, ``fell``: a RESULT of ``slipfit simulate`` (the gait completed the requested
  steps, or an event failed; SPEC section 9 says only that simulate "returns RESULT").
- ``guess``: an unsolved starting point of the NLP (``GaitProblem.warm_point``), never returned
  to a user as a result.
- ``unverified``: a fit start that converged on its mesh but was not verified on a finer one (a
  worse local optimum than the best; recorded with its objective).
- ``failed``: a fit whose every start failed.
- ``timeout``, ``error``: a stored cohort fit that exceeded its wall-time budget, or whose
  worker raised (refit by a rerun).
"""
from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    """Status of a gait, fit or stored result (see the module docstring)."""

    SOLVED = "solved"
    INFEASIBLE = "infeasible"
    NOT_CONVERGED = "not_converged"
    FAILED_VERIFICATION = "failed_verification"
    INVALID_INPUT = "invalid_input"
    SIMULATED = "simulated"
    FELL = "fell"
    GUESS = "guess"
    UNVERIFIED = "unverified"
    FAILED = "failed"
    TIMEOUT = "timeout"
    ERROR = "error"


#: The RESULT statuses of SPEC section 9.
SPEC_STATUSES: tuple[Status, ...] = (Status.SOLVED, Status.INFEASIBLE, Status.NOT_CONVERGED,
                                     Status.FAILED_VERIFICATION, Status.INVALID_INPUT)
#: Statuses of a gait result (``GaitResult``): the SPEC's and the unsolved starting point.
GAIT_STATUSES: tuple[Status, ...] = SPEC_STATUSES + (Status.GUESS,)
#: Statuses of a simulation RESULT.
SIMULATION_STATUSES: tuple[Status, ...] = (Status.SIMULATED, Status.FELL, Status.INVALID_INPUT)
#: Statuses of a fit start record.
START_STATUSES: tuple[Status, ...] = (Status.SOLVED, Status.UNVERIFIED, Status.FAILED)
#: Statuses of a fit (``FitResult``) and of a stored cohort fit.
FIT_STATUSES: tuple[Status, ...] = (Status.SOLVED, Status.FAILED, Status.TIMEOUT, Status.ERROR)
#: Stored fits with these statuses are final (skipped by a rerun); the others are refit.
FINAL_FIT_STATUSES: tuple[Status, ...] = (Status.SOLVED, Status.FAILED)
