"""Analysed trials (:func:`.analysis.analyse_table`) -> one SUBJECT dict (SPEC sec. 9).

The dict is what :class:`slipfit.fits.subjects.subject.Subject`, ``slipfit fit`` and
``slipfit cohort`` take as it is: known target names only (``step_frequency``, not also
``cadence``), per-leg values only for legs that have one, GRF curves per leg with their spread,
``spread`` beside ``targets`` (the stride-to-stride SD of each target, where there are two or
more values) and ``provenance`` (files, settings, the source of every target, the quantities
that are missing and why, mass check, COM method, regressions, warnings).

Pooling rule: a per-leg target takes the PLATE values of that leg when there are any (force
events and COP); values that need a kinematic event (``plates+markers``) fill only what the
plates cannot give.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from slipfit.models.jsonio import jsonable

from . import com as _com
from . import regressions as rg
from .analysis import MIXED, PLATES
from .errors import IngestError
from .io.table import warn

#: Why a target can be missing, by what it needs (used in ``provenance.missing``).
NEEDS = {
    "stance_time": "a whole contact of that foot on a plate",
    "cop_displacement": "a whole contact of that foot on a plate",
    "peak_fy": "a whole contact of that foot on a plate",
    "double_support": "two consecutive contacts on plates with that foot leading",
    "step_time": "two consecutive touchdowns (plates or foot markers) with that foot leading",
    "step_length": "two consecutive touchdowns with heel positions (markers or plate COP)",
    "single_support": "the other foot's lift-off and next touchdown (plates or foot markers)",
    "theta_td": "a plate touchdown inside the time the COM is known",
    "theta_lo": "a plate lift-off inside the time the COM is known",
}


def _per_leg(records, key, value, legs):
    """Mean, SD, count and sources per leg; plate values first (see the module docstring)."""
    out, spread, n, src = {}, {}, {}, {}
    for leg in legs:
        rows = [r for r in records if r[key] == leg and r.get(value) is not None
                and math.isfinite(r[value])]
        plate = [r for r in rows if r.get("source", PLATES) == PLATES]
        use = plate or rows
        if not use:
            continue
        m, s, k = rg.mean_sd([r[value] for r in use])
        out[leg], n[leg] = m, k
        if math.isfinite(s):
            spread[leg] = s
        src[leg] = PLATES if plate else MIXED
    return out, spread, n, src


def subject_from_analyses(analyses: list[dict], mass_kg: float, *, subject_id: str = "subject",
                          leg_length_m: float | None = None, height_m: float | None = None,
                          heel_m: float = 0.0, leg_length_source: str = "auto",
                          notes: list | None = None, settings: Mapping | None = None) -> dict:
    """Pool analysed trials into the subject dict (see the module docstring)."""
    notes = list(notes or [])
    for an in analyses:
        notes += an["notes"]
    legs = analyses[0]["feet"]
    files = ", ".join(an["source"] for an in analyses)
    stances = [r for an in analyses for r in an["stances"]]
    steps = [r for an in analyses for r in an["steps"]]
    sss = [r for an in analyses for r in an["single_support"]]
    strd = [r for an in analyses for r in an["strides"]]
    missing: dict[str, str] = {}
    for an in analyses:
        for k, v in an["missing"].items():
            missing[k if len(analyses) == 1 else f"{an['source']}: {k}"] = v
    # leg length
    l0_leg, _, _, _ = _per_leg(stances, "foot", "l0_eq41", legs)
    l0_data, l0_data_sd, _ = rg.mean_sd([r.get("l0_eq41") for r in stances])
    l0_height = _com.leg_length_from_height(height_m, heel_m=heel_m) if height_m else None
    if leg_length_m is not None:
        l0, l0_src = float(leg_length_m), "given"
    elif leg_length_source == "height":
        if l0_height is None:
            raise ValueError("leg_length_source='height' needs height_m")
        l0, l0_src = l0_height, "height (Winter 0.530 H + heel)"
    elif math.isfinite(l0_data):
        l0, l0_src = l0_data, "data (eq. 4.1)"
    elif l0_height is not None:
        l0, l0_src = l0_height, "height (Winter 0.530 H + heel)"
        warn("leg length: no touchdown with a known COM; taken from body height", notes)
    else:
        raise IngestError(files, "leg length: no plate touchdown with a known COM (eq. 4.1 needs "
                          "a whole step on plates or pelvis markers); give the leg length or the "
                          "body height")
    if l0_height is not None and math.isfinite(l0_data) and abs(l0_data / l0_height - 1) > 0.1:
        warn(f"leg length from the data (eq. 4.1) {l0_data:.3f} m and from height "
             f"{l0_height:.3f} m differ by more than 10 %", notes)
    targets, spreads, counts, sources = {}, {}, {}, {}

    def put(name, vals, sd, n, src):
        for leg in legs:
            if leg not in vals:
                missing[f"{name}.{leg}"] = f"needs {NEEDS.get(name, 'data the files lack')}"
        if vals:
            targets[name], counts[name], sources[name] = vals, n, src
            if sd:
                spreads[name] = sd

    put("stance_time", *_per_leg(stances, "foot", "stance_time", legs))
    put("single_support", *_per_leg(sss, "foot", "single_support", legs))
    put("double_support", *_per_leg(steps, "leading", "double_support", legs))
    put("step_time", *_per_leg(steps, "leading", "step_time", legs))
    put("step_length", *_per_leg(steps, "leading", "step_length", legs))
    put("cop_displacement", *_per_leg(stances, "foot", "cop_displacement", legs))
    put("peak_fy", *_per_leg(stances, "foot", "peak_fy", legs))
    put("theta_td", *_per_leg(stances, "foot", "theta_td", legs))
    put("theta_lo", *_per_leg(stances, "foot", "theta_lo", legs))
    for leg in legs:
        if any(r["leading"] == leg and r["source"] != PLATES for r in steps) and \
                f"double_support.{leg}" in missing:
            missing[f"double_support.{leg}"] = (
                "the step with this foot leading has a touchdown or lift-off off the plates; a "
                "kinematic (marker) event is too uncertain for a double support (Zeni "
                "touchdowns here 31-98 ms before the force touchdown)")
    st = targets.get("step_time", {})
    sl = targets.get("step_length", {})
    stride_src = None
    if all(l in st for l in legs):
        stride_time = sum(st[l] for l in legs)
        st_sd = math.sqrt(sum(spreads.get("step_time", {}).get(l, math.nan) ** 2 for l in legs))
        stride_src = "sum of the step times"
    else:
        m_, s_, _ = rg.mean_sd([r["stride_time"] for r in strd])
        stride_time, st_sd = m_, s_
        if math.isfinite(m_):
            warn("stride_time: not both steps measured; from same-foot touchdowns", notes)
            stride_src = "same-foot touchdowns"
    if all(l in sl for l in legs):
        stride_length = sum(sl[l] for l in legs)
        sl_sd = math.sqrt(sum(spreads.get("step_length", {}).get(l, math.nan) ** 2 for l in legs))
    else:
        stride_length, sl_sd, _ = rg.mean_sd([r["stride_length"] for r in strd
                                              if r.get("stride_length") is not None])
    if math.isfinite(stride_time):
        targets["stride_time"] = stride_time
        sources["stride_time"] = stride_src
        if math.isfinite(st_sd):
            spreads["stride_time"] = st_sd
        m_, s_, n_ = rg.mean_sd([r["stride_time"] for r in strd])
        spreads_same_foot = {"mean": m_, "sd": s_, "n": n_}
    else:
        missing["stride_time"] = "needs two touchdowns of one foot or both steps"
        spreads_same_foot = None
    if math.isfinite(stride_length):
        targets["stride_length"] = stride_length
        if math.isfinite(sl_sd):
            spreads["stride_length"] = sl_sd
    else:
        missing["stride_length"] = "needs heel positions at two touchdowns of one foot or both steps"
    # walking speed: plate strides (SPEC: stride length / stride time), else pelvis markers
    plate_strides = all(sources.get("step_time", {}).get(l) == PLATES for l in legs) and \
        all(sources.get("step_length", {}).get(l) == PLATES for l in legs)
    marker_speeds = [an["speed_markers"] for an in analyses if an.get("speed_markers")]
    speed_est = {}
    if "stride_time" in targets and "stride_length" in targets:
        speed_est["stride_length/stride_time"] = targets["stride_length"] / targets["stride_time"]
    if marker_speeds:
        speed_est["pelvis markers"] = float(np.mean([m["value_mps"] for m in marker_speeds]))
    if plate_strides and "stride_length/stride_time" in speed_est:
        speed, speed_src = speed_est["stride_length/stride_time"], "stride length / stride time (plates)"
    elif "pelvis markers" in speed_est:
        speed, speed_src = speed_est["pelvis markers"], (
            "mean pelvis-marker velocity over the plate contacts ("
            + ", ".join(marker_speeds[0]["markers"]) + ")")
    elif "stride_length/stride_time" in speed_est:
        speed, speed_src = speed_est["stride_length/stride_time"], "stride length / stride time"
    else:
        speed, speed_src = None, None
        missing["speed"] = "no whole stride and no pelvis markers"
    if speed is not None:
        targets["speed"] = speed
        sources["speed"] = speed_src
    if st:
        targets["step_frequency"] = {l: 1.0 / v for l, v in st.items()}
        sources["step_frequency"] = dict(sources["step_time"])
    if "single_support" in targets and "stride_time" in targets:
        targets["single_support_pct"] = {l: 100 * v / stride_time
                                         for l, v in targets["single_support"].items()}
    if "double_support" in targets and "stride_time" in targets:
        targets["double_support_pct"] = {l: 100 * v / stride_time
                                         for l, v in targets["double_support"].items()}
    ap = [v for an in analyses for v in an["apex_speed"]]
    if ap:
        targets["apex_speed"], sd, _ = rg.mean_sd(ap)
        if math.isfinite(sd):
            spreads["apex_speed"] = sd
    ce = [r.get("com_excursion") for r in strd if r.get("com_excursion") is not None]
    if ce:
        targets["com_excursion"], sd, _ = rg.mean_sd(ce)
        if math.isfinite(sd):
            spreads["com_excursion"] = sd
    # regressions per leg (pooled over files)
    params = {"td_angle": dict(targets.get("theta_td", {})), "mu": {}, "k": {}}
    r2 = {"k": {}, "mu": {}}
    reg = {"k": {}, "mu": {}}
    for leg in legs:
        smp = [an["samples"][leg] for an in analyses if an["samples"][leg]["force"].size]
        if not smp:
            missing[f"params.k.{leg}"] = "no plate stance with a known COM: no stiffness or mu"
            continue
        cat = {k: np.concatenate([s[k] for s in smp]) for k in smp[0]}
        kf = rg.stiffness_fit(cat["force"], cat["length"], l0, mass_kg)
        mf = rg.mu_fit(cat["dp"], cat["dth"], l0)
        params["k"][leg], r2["k"][leg], reg["k"][leg] = kf["k_tilde"], kf["r2"], kf
        params["mu"][leg], r2["mu"][leg], reg["mu"][leg] = mf["mu"], mf["r2"], mf
    # a CASE parameter is per leg for BOTH legs or not at all: one-leg values stay in provenance
    one_leg = {k: v for k, v in params.items() if v and set(v) != set(legs)}
    for k, v in one_leg.items():
        missing[f"params.{k}"] = (f"measured for leg(s) {sorted(v)} only ({k} of a fit needs every "
                                  "leg; left to the fit)")
    params = {k: v for k, v in params.items() if v and set(v) == set(legs)}
    # curves
    grf, power = {}, {}
    for leg in legs:
        cv = {k: [c for an in analyses for c in an["curves"][leg][k]]
              for k in analyses[0]["curves"][leg]}
        if not cv["fx"]:
            continue
        T = float(np.mean(cv["stance_time"]))
        n = len(cv["fx"][0])
        g = {"t": np.linspace(0, T, n), "fx": np.mean(cv["fx"], 0), "fy": np.mean(cv["fy"], 0),
             "unit": "N", "axis": "time", "n_stances": len(cv["fx"])}
        if len(cv["fx"]) > 1:
            g["fx_sd"], g["fy_sd"] = np.std(cv["fx"], 0, ddof=1), np.std(cv["fy"], 0, ddof=1)
        grf[leg] = g
        if cv["power"]:
            power[leg] = {"t": np.linspace(0, T, n), "p": np.mean(cv["power"], 0),
                          "p_vertical": np.mean(cv["power_y"], 0), "unit": "W", "axis": "time",
                          "n_stances": len(cv["power"])}
    subject = {
        "id": subject_id, "mass_kg": float(mass_kg), "leg_length_m": float(l0),
        "legs": list(legs), "targets": targets, "spread": spreads,
    }
    if speed is not None:
        subject["speed_mps"] = float(speed)
    if grf:
        subject["grf"] = grf
    if params:
        subject["params"] = params
    subject["provenance"] = {
        "files": [an["source"] for an in analyses], "settings": dict(settings or {}),
        "sources": sources, "missing": missing, "counts": counts,
        "speed_estimates_mps": speed_est,
        "mass_from_forces_kg": [an["mass_from_forces_kg"] for an in analyses],
        "mass_diff_pct": [an["mass_diff_pct"] for an in analyses],
        "mass_windows": [an["mass_windows"] for an in analyses],
        "leg_length": {"value_m": l0, "source": l0_src, "eq41_mean_m": l0_data,
                       "eq41_sd_m": l0_data_sd, "eq41_per_leg_m": l0_leg,
                       "from_height_m": l0_height,
                       "lift_off_per_leg_m": _per_leg(stances, "foot", "leg_length_lo", legs)[0]},
        "com": [{k: an["com"].get(k) for k in ("window", "valid", "offset_rms_m", "mean_vx",
                                              "mean_vx_from", "drift_removed", "height_mode",
                                              "leg_length_hint_m", "position_method", "pelvis")}
                for an in analyses],
        "kinematic_events": [an.get("kinematic_events") for an in analyses],
        "plate_contacts": [an.get("contacts") for an in analyses],
        "stride_time_same_foot": spreads_same_foot,
        "com_power": power, "r2": r2, "regressions": reg, "one_leg_params": one_leg,
        "warnings": notes,
    }
    return _clean(subject)


def _clean(subject: dict) -> dict:
    """JSON-safe (NaN -> None) and with no None target or spread entries."""
    out = jsonable(subject)
    for key in ("targets", "spread"):
        d = out.get(key) or {}
        for name in list(d):
            v = d[name]
            if isinstance(v, dict):
                d[name] = {l: x for l, x in v.items() if x is not None}
                if not d[name]:
                    del d[name]
            elif v is None:
                del d[name]
    return out
