"""Importable problem factories (SPEC golden cases and issue examples) shared by tests,
benchmarks and notebooks.  Each returns a fresh SPEC section 9 CASE dict."""
from __future__ import annotations

import math
from typing import Any


def geyer_2006_case() -> dict[str, Any]:
    """Geyer, Seyfarth, Blickhan 2006 walking (SPEC sec. 8): m = 80 kg, l0 = 1 m, k = 14 kN/m,
    attack angle 69 deg from horizontal, E = 816 J."""
    return {"model": {"cop": "fixed", "touchdown": "angle", "legs": ["R", "L"], "symmetric": True},
            "params": {"k": 14000 * 1.0 / (80 * 9.81), "td_angle": math.radians(21)},
            "energy": 816 / (80 * 9.81), "subject": {"mass_kg": 80.0, "leg_length_m": 1.0}}


def tan_case(n_gamma: float = 4.0, *, k: float = 20.0, td_angle_deg: float = 20.0, d: float = 0.1,
             apex_speed: float = 0.35) -> dict[str, Any]:
    """Symmetric heeled-gait (tan law) case; the defaults walk for n_gamma in [2.1, 4]."""
    return {"model": {"cop": "tan", "legs": ["R", "L"], "symmetric": True},
            "params": {"k": k, "td_angle": math.radians(td_angle_deg), "d": d, "n_gamma": n_gamma},
            "apex_speed": apex_speed}


def omega1_case() -> dict[str, Any]:
    return {"model": {"cop": "omega1", "symmetric": True},
            "params": {"k": 25.5, "td_angle": math.radians(20), "u_td": 0.05}, "apex_speed": 0.30}


def omega2_case() -> dict[str, Any]:
    return {"model": {"cop": "omega2", "symmetric": True},
            "params": {"k": 25.5, "td_angle": math.radians(20), "mu": 0.2}, "apex_speed": 0.30}


def vbla_case() -> dict[str, Any]:
    return {"model": {"cop": "fixed", "touchdown": "vbla", "symmetric": True},
            "params": {"k": 20.0, "rho": 0.3}, "apex_speed": 0.35}


def asymmetric_fixed_case() -> dict[str, Any]:
    """Issue 3's asymmetric fixed-pivot gait: an independent simulator finds x - p = 0.02342,
    y = 0.97082 at the first apex."""
    return {"model": {"cop": "fixed", "legs": ["R", "L"], "symmetric": False},
            "params": {"k": {"R": 26.0, "L": 25.5},
                       "td_angle": {"R": math.radians(20.5), "L": math.radians(21)}},
            "apex_speed": 0.2752}


def asymmetric_omega2_case() -> dict[str, Any]:
    """Hemiparetic-style omega2 gait with the more-paretic leg's stiffness free."""
    return {"model": {"cop": "omega2", "legs": ["MP", "LP"], "symmetric": False},
            "params": {"k": {"MP": 24.0, "LP": 25.5}, "td_angle": {"MP": 0.33, "LP": 0.35},
                       "mu": {"MP": 0.15, "LP": 0.2}},
            "apex_speed": 0.30, "free": ["k.MP"]}


def stiff_case() -> dict[str, Any]:
    """Stiff legs as in the thesis' stroke fits (k~ = 500, small touchdown angle)."""
    return {"model": {"cop": "fixed", "symmetric": True},
            "params": {"k": 500.0, "td_angle": math.radians(5)}, "apex_speed": 0.2}


ALL_CASES = {"geyer_2006": geyer_2006_case, "tan_4": lambda: tan_case(4.0), "tan_3": lambda: tan_case(3.0),
             "tan_2.1": lambda: tan_case(2.1), "omega1": omega1_case, "omega2": omega2_case,
             "vbla": vbla_case, "asymmetric_fixed": asymmetric_fixed_case,
             "asymmetric_omega2": asymmetric_omega2_case, "stiff": stiff_case}
