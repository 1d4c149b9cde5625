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
- ``failed``: a fit start that failed (its record says why and :attr:`StartRecord.solver_status`
  which SPEC status its last solve had).  A fit whose every start failed reports the SPEC status
  of the start that came closest (:func:`closest_to_solved`); stores written before say
  ``failed`` for such a fit, which is still read.
- ``timeout``, ``error``: a stored cohort fit that exceeded its wall-time budget, or whose
  worker raised (refit by a rerun).
- ``unreadable``: a stored cohort fit whose JSON cannot be read or is not a valid fit document
  (truncated, corrupt, foreign), or a ``results.csv`` row without its JSON: never counted as
  solved, refit by a rerun.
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
    UNREADABLE = "unreadable"


#: The RESULT statuses of SPEC section 9.
SPEC_STATUSES: tuple[Status, ...] = (Status.SOLVED, Status.INFEASIBLE, Status.NOT_CONVERGED,
                                     Status.FAILED_VERIFICATION, Status.INVALID_INPUT)
#: Statuses of a gait result (``GaitResult``): the SPEC's and the unsolved starting point.
GAIT_STATUSES: tuple[Status, ...] = SPEC_STATUSES + (Status.GUESS,)
#: Statuses of a simulation RESULT.
SIMULATION_STATUSES: tuple[Status, ...] = (Status.SIMULATED, Status.FELL, Status.INVALID_INPUT)
#: Statuses of a fit start record.
START_STATUSES: tuple[Status, ...] = (Status.SOLVED, Status.UNVERIFIED, Status.FAILED)
#: Statuses of a fit (``FitResult``): the SPEC's (invalid input raises instead).
FIT_RESULT_STATUSES: tuple[Status, ...] = (Status.SOLVED, Status.INFEASIBLE, Status.NOT_CONVERGED,
                                           Status.FAILED_VERIFICATION)
#: Statuses of a stored cohort fit: a fit's, ``failed`` (stores written before a fit reported
#: its best start's SPEC status), and the batch's own.
FIT_STATUSES: tuple[Status, ...] = FIT_RESULT_STATUSES + (Status.FAILED, Status.TIMEOUT, Status.ERROR)
#: Stored fits with these statuses are final (skipped by a rerun); the others are refit.
FINAL_FIT_STATUSES: tuple[Status, ...] = FIT_RESULT_STATUSES + (Status.FAILED,)
#: Statuses of a stored fit that was not read as a fit (never final, never solved).
STORE_ONLY_STATUSES: tuple[Status, ...] = (Status.UNREADABLE,)

#: Unsolved SPEC statuses from the closest to a solution to the farthest: converged but not
#: verified, stopped before converging, locally infeasible.
_CLOSENESS = (Status.FAILED_VERIFICATION, Status.NOT_CONVERGED, Status.INFEASIBLE)


def closest_to_solved(statuses) -> Status:
    """The SPEC status of a fit whose every start failed: of its starts' last-solve statuses
    (``None`` for a start that never reached the solver), the one closest to a solution
    (failed_verification before not_converged before infeasible); ``not_converged`` when no
    start reached the solver."""
    given = {Status(s) for s in statuses if s is not None}
    return next((s for s in _CLOSENESS if s in given), Status.NOT_CONVERGED)
