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


__all__ = ["__version__", "simulate"]
