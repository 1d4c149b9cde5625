"""slipfit: fit SLIP walking models with a moving centre of pressure to gait data."""
from __future__ import annotations

from typing import Any, Mapping

__version__ = "0.1.0"


def simulate(case: Mapping[str, Any], steps: int = 2) -> dict[str, Any]:
    """Simulate a SPEC section 9 CASE from its apex; the Python twin of ``slipfit simulate``.

    See :func:`slipfit.models.simulate.simulate_case` (RESULT status ``"simulated"``, ``"fell"``
    or ``"invalid_input"``).
    """
    from slipfit.models.simulate import simulate_case

    return simulate_case(case, steps)


def solve(case: Mapping[str, Any], **options: Any) -> dict[str, Any]:
    """Solve a SPEC section 9 CASE for its periodic gait; the Python twin of ``slipfit solve``.

    Returns the RESULT dict; ``status`` is ``"solved"`` only when the NLP solution was
    re-simulated and verified.  Options: see :class:`slipfit.ocp.solve.SolveOptions`.
    """
    from slipfit.ocp.solve import solve as _solve

    return _solve(case, **options)


def fit(subject: Mapping[str, Any], **options: Any) -> dict[str, Any]:
    """Fit the model to a subject (SPEC section 9 fit contract); the twin of ``slipfit fit``."""
    from slipfit.fits.fitting.fit import fit_dict

    return fit_dict(subject, **options)


def predict(fit: Any, walking_speed: float, **options: Any) -> dict[str, Any]:
    """The RESULT of a fitted subject walking at ``walking_speed`` m/s (SPEC section 9 predict
    contract); the twin of ``slipfit predict``.  ``fit``: a solved FIT dict (``slipfit.fit``) or a
    :class:`slipfit.fits.fitting.result.FitResult`.  See :func:`slipfit.fits.fitting.predict.predict`."""
    from slipfit.fits.fitting.predict import predict as _predict

    return _predict(fit, walking_speed=walking_speed, **options)


__all__ = ["__version__", "simulate", "solve", "fit", "predict"]
