"""Start states of reference gaits for the simulator, shared by tests and benchmarks.

Each entry is ``(ModelConfig, params dict, ApexState)`` of a symmetric gait near its periodic
apex (Geyer 2006 of SPEC sec. 8 where it applies)."""
from __future__ import annotations

import math

from .case import ApexState
from .params import ModelConfig
from .units import G

GEYER_K = 14000.0 * 1.0 / (80.0 * G)
"""Geyer, Seyfarth, Blickhan 2006: k = 14 kN/m, m = 80 kg, l0 = 1 m, as k~."""
GEYER_TD = math.radians(21.0)
GEYER_E = 816.0 / (80.0 * G)


def vx_from_energy(E: float, y: float, k: float) -> float:
    """Apex speed at x - p = 0 (leg vertical, l = y) for energy E, by hand."""
    return math.sqrt(2 * (E - y - k * (1 - y) ** 2 / 2))


def simulation_starts() -> dict[str, tuple[ModelConfig, dict, ApexState]]:
    """Named reference starts: fixed (Geyer), tan, omega1, omega2, vbla, stiff (k~ 500)."""
    return {
        "fixed": (ModelConfig(), {"k": GEYER_K, "td_angle": GEYER_TD},
                  ApexState("R", 0.0, 0.970835, vx_from_energy(GEYER_E, 0.970835, GEYER_K))),
        "tan": (ModelConfig(cop="tan"), {"k": 25.5, "td_angle": GEYER_TD, "d": 0.15, "n_gamma": 4.0},
                ApexState("R", 0.0, 0.975235, 0.30)),
        "omega1": (ModelConfig(cop="omega1"), {"k": GEYER_K, "td_angle": GEYER_TD, "u_td": 0.05},
                   ApexState("R", 0.0, 0.9708, 0.35, 0.02, 0.05)),
        "omega2": (ModelConfig(cop="omega2"), {"k": GEYER_K, "td_angle": GEYER_TD, "mu": 0.1},
                   ApexState("R", 0.0, 0.9708, 0.35)),
        "vbla": (ModelConfig(touchdown="vbla"), {"k": GEYER_K, "rho": 0.3},
                 ApexState("R", 0.0, 0.9708, 0.35)),
        "stiff": (ModelConfig(), {"k": 500.0, "td_angle": math.radians(5.0)},
                  ApexState("R", 0.0, 0.99833, 0.2)),
    }
