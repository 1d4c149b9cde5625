"""Subjects and a fast model variant shared by the cohort and store tests."""
from __future__ import annotations

#: A fast test-only variant: fixed COP, only k free, one target (seconds per fit).
KFIT = {"kfit": dict(model={"cop": "fixed"}, free=["k"], targets=["step_length"], start_box=1.0,
                     fallback=False)}


def geyer_subject(sid: str, step_length_m: float = 0.514) -> dict:
    """Geyer 2006 walker (SPEC section 8): 80 kg, l0 = 1 m, k~ 17.8, 21 deg; ``speed_mps`` 1.097
    m/s (the golden gait's APEX speed; its walking speed is 1.157 m/s)."""
    return {"id": sid, "mass_kg": 80.0, "leg_length_m": 1.0, "legs": ["R", "L"], "speed_mps": 1.097,
            "targets": {"step_length": {"R": step_length_m, "L": step_length_m}},
            "model": {"cop": "fixed", "symmetric": True}, "params": {"k": 17.8, "td_angle": 0.3665}}
