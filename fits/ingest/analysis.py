"""One trial's force table (+ markers) -> per-stance, step and stride records (thesis sec. 4.1).

:func:`analyse_table`:

1. stances per foot from the vertical force (:func:`.events.detect_stances`); with markers, the
   contacts off the plates from kinematic events (:func:`.events.merge_kinematic`, Zeni et al.
   2008), their force unknown;
2. steps (keyed by the leading leg), single supports and strides; each record names its
   source: ``plates`` (force events, COP) or ``plates+markers`` (a kinematic event; heel
   markers for lengths).  Double support only from plate events: kinematic touchdowns are
   uncertain by tens of ms (Zeni's TD came 31-98 ms before the 20 N touchdown in our lab files);
3. the time where every foot's force is known ("covered": in a plate stance, or between an
   observed LO and the next TD); the mass from the mean vertical force over whole covered strides
   (whole covered steps as a fallback), checked against the stated mass, only where such a
   window exists;
4. COM by double integration over that window, placed by the pelvis markers or the GRF line of
   action (:mod:`.com`); with no such window but pelvis markers, the COM path is the pelvis
   centre itself (low-passed, differentiated for velocities); with neither, no COM;
5. leg length by eq. 4.1, touchdown angles, force-length stiffness, omega2 slope mu (where the
   COM is known); GRF and COM-power curves per plate stance.

Whatever a trial cannot give is left out and listed in ``missing`` with the reason.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np
import pandas as pd

from . import com as _com
from . import regressions as rg

from .errors import IngestError
from .events import (Stance, cop_zero_slope_events, detect_stances, merge_kinematic,
                         pair_steps, strides)
from .io.table import foot_arrays, warn
from .kinematics import ZENI, foot_marker_names, marker_xyz, pelvis_centre, zeni_events

G = _com.G
LEG_ORDER = {"R": 0, "L": 1, "MP": 2, "LP": 3}
PLATES = "plates"
MIXED = "plates+markers"
#: Samples at each end of a plate contact whose COP is not used for the heel/toe points (in
#: resampled files they are interpolated with the unloaded zeros).
EDGE_SAMPLES = 2


# ----------------------------------------------------------------------------------------------
def _intervals_union(iv):
    iv = sorted(iv)
    out = []
    for a, b in iv:
        if out and a <= out[-1][1] + 1e-12:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out


def _intersect(a, b):
    out = []
    for a0, a1 in a:
        for b0, b1 in b:
            lo, hi = max(a0, b0), min(a1, b1)
            if hi > lo:
                out.append([lo, hi])
    return _intervals_union(out)


def covered_intervals(stances: list[Stance], feet: list[str]):
    """Time intervals in which every foot's FORCE is known: in a plate stance (observed at either
    end), or in the air between an observed LO and the next observed TD (of any source)."""
    cov = None
    for foot in feet:
        ss = sorted([s for s in stances if s.foot == foot], key=lambda s: s.t_td)
        known = []
        for s in ss:
            if s.on_plate and (s.td_observed or s.lo_observed):
                known.append([s.t_td, s.t_lo])
        for a, b in zip(ss[:-1], ss[1:]):
            if a.lo_observed and b.td_observed:
                known.append([a.t_lo, b.t_td])
        known = _intervals_union(known)
        cov = known if cov is None else _intersect(cov, known)
    return cov or []


def _inside(intervals, a, b, tol=1e-9):
    return any(lo - tol <= a and b <= hi + tol for lo, hi in intervals)


def mass_windows(stances, feet, covered):
    """Whole strides inside the covered time (longest run of one foot), else whole steps.

    Returns ``(windows, kind, foot)``; kind is "strides", "steps" or None (no window)."""
    best = ([], None)
    for foot in feet:
        runs, run = [], []
        for a, b in strides(stances, foot):
            if _inside(covered, a, b):
                if run and abs(run[-1][1] - a) > 1e-12:
                    runs.append(run)
                    run = []
                run.append((a, b))
            elif run:
                runs.append(run)
                run = []
        if run:
            runs.append(run)
        for r in runs:
            if sum(b - a for a, b in r) > sum(b - a for a, b in best[0]):
                best = (r, foot)
    if best[0]:
        return best[0], "strides", best[1]
    tds = sorted([s for s in stances if s.td_observed], key=lambda s: s.t_td)
    steps = [(a.t_td, b.t_td) for a, b in zip(tds[:-1], tds[1:])
             if a.foot != b.foot and _inside(covered, a.t_td, b.t_td)]
    return steps, ("steps" if steps else None), None


def _source(*stances: Stance) -> str:
    return PLATES if all(s.on_plate for s in stances) else MIXED


def _pelvis_path(markers, src):
    """Pelvis centre (x, y) of ``markers`` on its own time base, or None without pelvis markers."""
    try:
        centre, names = pelvis_centre(markers, src)
    except ValueError:
        return None
    tm = markers["time"].to_numpy(dtype=float)
    return {"t": tm, "x": centre[:, 0], "y": centre[:, 1], "names": names,
            "source": markers.attrs.get("source", src)}


def _smooth_path(tm, v, t, cutoff_hz: float = 6.0):
    """A marker coordinate low-passed (zero-lag 2nd-order Butterworth run both ways at
    ``cutoff_hz``, the usual gait-marker filter) and put onto ``t`` by a cubic spline; returns
    ``(value, derivative)``, NaN outside the marker time."""
    from scipy.interpolate import CubicSpline
    from scipy.signal import butter, filtfilt
    ok = np.isfinite(v)
    tm, v = tm[ok], v[ok]
    rate = 1.0 / float(np.median(np.diff(tm)))
    if tm.size > 15 and cutoff_hz < 0.5 * rate:
        b, a = butter(2, cutoff_hz / (0.5 * rate))
        v = filtfilt(b, a, v)
    cs = CubicSpline(tm, v)
    inside = (t >= tm[0]) & (t <= tm[-1])
    tc = np.clip(t, tm[0], tm[-1])
    return np.where(inside, cs(tc), np.nan), np.where(inside, cs(tc, 1), np.nan)


def _heel_toe(plate_st, cop, cop_points):
    """Sample indices of each plate stance's COP at TD (heel) and LO (toe)."""
    heel, toe = {}, {}
    for s in plate_st:
        n_s = s.i_lo - s.i_td + 1
        m_s = max(1, int(round(0.3 * n_s)))
        e = EDGE_SAMPLES if n_s > 4 * EDGE_SAMPLES + 2 else 0
        seg = np.array(cop[s.foot][s.i_td:s.i_lo + 1], float)
        if e:
            seg[:e] = np.nan
            seg[-e:] = np.nan
        if cop_points == "heel" and np.isfinite(seg[:m_s]).any() and np.isfinite(seg[-m_s:]).any():
            heel[id(s)] = s.i_td + int(np.nanargmin(seg[:m_s]))
            toe[id(s)] = s.i_lo - m_s + 1 + int(np.nanargmax(seg[-m_s:]))
        else:
            heel[id(s)], toe[id(s)] = s.i_td + e, s.i_lo - e
    return heel, toe


# ----------------------------------------------------------------------------------------------
def analyse_table(table, mass_kg: float, *, markers: pd.DataFrame | None = None,
                  kinematic_events: bool = True, calibrate_events: bool = True,
                  belt_speed: float | None = None, leg_length_m: float | None = None,
                  threshold_n: float = 20.0, off_threshold_n: float | None = None,
                  min_stance_s: float = 0.1, refine_events: bool = False, events: str = "force",
                  load_fraction: float = 0.05, mass_warn_pct: float = 1.0,
                  mass_error_pct: float = 10.0, n_curve: int = 101, height_m: float | None = None,
                  heel_m: float = 0.0, com_height: str = "auto", cop_points: str = "heel",
                  td_tol_s: float = 0.03, pelvis: Mapping | None = None,
                  require_all_feet: bool = False) -> dict:
    """Analyse one trial; returns per-stance/step/stride records, pooled samples and ``missing``.

    ``markers``: a marker table in our frame (``time``, ``<name>_x/_y/_z`` in m; from a .trc or
    a .c3d): its pelvis markers give the COM constants (or path) and the walking speed; with
    ``kinematic_events`` its heel/toe markers give the contacts off the plates (Zeni et al.
    2008; ``calibrate_events`` shifts them by their mean offset from this trial's plate events).
    ``pelvis``: a ready pelvis path ``{"t", "x", "y", "names", "source"}`` instead.
    ``events``: "force" (threshold) or "cop" (thesis Fig. 4.4 zero-slope COP points, used for
    the spatio-temporal targets and regressions; COM and mass always use the force events).
    ``load_fraction``: samples with the foot's fy above this share of body weight enter the COM
    placement and the regressions.  ``com_height``: "grf", "leg_length" or "auto" (see
    :func:`.com.locate_com_with_leg_length`).  ``cop_points``: "heel" (the zero-slope points of
    the COP) or "edge" (first/last loaded sample) for a stance's COP at TD/LO.
    ``require_all_feet``: every foot must have a whole plate contact (else one foot suffices).
    """
    src = table.attrs.get("source", "table")
    notes: list[str] = list(table.attrs.get("warnings", []))
    missing: dict[str, str] = {}
    t, F = foot_arrays(table)
    feet = sorted(F, key=lambda f: LEG_ORDER.get(f, 9))
    if len(feet) != 2:
        raise IngestError(src, f"need exactly two feet, found {feet}")
    if events not in ("force", "cop"):
        raise ValueError(f"events must be 'force' or 'cop', got {events!r}")
    if cop_points not in ("heel", "edge"):
        raise ValueError(f"cop_points must be 'heel' or 'edge', got {cop_points!r}")
    cols = table.attrs.get("columns", {})
    t_rel = t - t[0]
    cop = {f: F[f]["cop_x"] + (belt_speed * t_rel if belt_speed else 0.0) for f in feet}
    # 1. events
    st_all, st_ref, no_plate, never = [], {}, {}, []
    for f in feet:
        kw = dict(foot=f, on_n=threshold_n, off_n=off_threshold_n, min_stance_s=min_stance_s,
                  source=src)
        ss = detect_stances(t, F[f]["fy"], refine=refine_events, notes=notes, **kw)
        rr = detect_stances(t, F[f]["fy"], refine=True, **kw)
        if not any(s.complete for s in ss):
            col = cols.get(f, {}).get("fy", "fy")
            loaded = bool(np.any(F[f]["fy"] >= threshold_n))
            reason = (f"no whole contact on a plate (column {col!r} is loaded only at the "
                      "record's start or end, or all through it)" if loaded else
                      f"never on a plate (column {col!r} never above {threshold_n:g} N)")
            left_out = [c for c in (table.attrs.get("contacts") or [])
                        if c.get("foot") == f and c.get("status") != "whole"]
            if left_out:
                reason += "; plate contacts left out: " + "; ".join(
                    f"plate {c['plate']} {c['t0']:.3f}-{c['t1']:.3f} s, {c['reason'] or c['status']}"
                    for c in left_out)
            no_plate[f] = reason
            if not loaded:
                never.append(f)
        st_ref.update({(f, r.i_td): r for r in rr})
        st_all += ss
    if len(no_plate) == len(feet):
        raise IngestError(src, "no usable contact: " + "; ".join(
            f"foot {f}: {r}" for f, r in no_plate.items()))
    # a foot whose force column is never loaded is a wrong column or a dead plate, unless the
    # table comes from plate contacts given to feet (a C3D: that foot was simply never on one)
    c3d = table.attrs.get("contacts") is not None
    bad = [f for f in no_plate if require_all_feet or (f in never and not c3d)]
    if bad:
        raise IngestError(src, no_plate[bad[0]], foot=bad[0])
    for f, r in no_plate.items():
        warn(f"{src}: foot {f}: {r}; its plate quantities are missing", notes)
        missing[f"foot {f}"] = r
    if events == "cop":
        st_all = [cop_zero_slope_events(t, cop[s.foot], s) if s.complete else s for s in st_all]
    # markers: pelvis path and kinematic events
    msrc = markers.attrs.get("source", src) if markers is not None else src
    pel = dict(pelvis) if pelvis is not None else None
    if pel is None and markers is not None:
        pel = _pelvis_path(markers, msrc)
        if pel is None:
            warn(f"{msrc}: no pelvis marker; COM position from the GRF line of action, no walking "
                 "speed or foot events from the markers", notes)
    kin_info = None
    foot_mk: dict = {}
    if markers is not None and kinematic_events:
        foot_mk = foot_marker_names(list(markers.attrs.get("markers") or []))
        if not foot_mk:
            warn(f"{msrc}: no heel and toe markers of a foot; no events for the contacts off the "
                 "plates", notes)
        elif pel is not None and belt_speed is None:
            kev = [e for e in zeni_events(markers, feet=foot_mk, source=msrc) if e.foot in feet]
            st_all, kin_info = merge_kinematic(st_all, kev, t, calibrate=calibrate_events)
            kin_info["method"] = ZENI
            kin_info["markers"] = {f: dict(m) for f, m in foot_mk.items()}
    plate_st = [s for s in st_all if s.on_plate]
    heel, toe = _heel_toe(plate_st, cop, cop_points)
    tm = markers["time"].to_numpy(dtype=float) if markers is not None else None

    def heel_marker_x(s: Stance) -> float | None:
        if s.foot not in foot_mk:
            return None
        p = marker_xyz(markers, foot_mk[s.foot]["heel"])[:, 0]
        ok = np.isfinite(p)
        if ok.sum() < 2 or not (tm[ok][0] <= s.t_td <= tm[ok][-1]):
            return None
        return float(np.interp(s.t_td, tm[ok], p[ok]))

    def _length(ahead: Stance, behind: Stance) -> tuple[float | None, str]:
        """Heel to heel (SPEC sec. 6): the heel markers at each touchdown when both are known
        (overground), else the COP at touchdown of two plate stances, else None."""
        if belt_speed is None:
            ha, hb = heel_marker_x(ahead), heel_marker_x(behind)
            if ha is not None and hb is not None:
                return ha - hb, "heel markers at touchdown"
        if ahead.on_plate and behind.on_plate:
            return float(cop[ahead.foot][heel[id(ahead)]] - cop[behind.foot][heel[id(behind)]]), \
                "COP at touchdown"
        return None, "no heel position at both touchdowns"

    # 3. coverage and mass
    covered = covered_intervals(st_all, feet)
    wins, kind, wfoot = mass_windows(st_all, feet, covered)
    fx_tot = sum(F[f]["fx"] for f in feet)
    fy_tot = sum(F[f]["fy"] for f in feet)
    bw = mass_kg * G
    m_forces = diff = None
    if wins:
        if kind == "steps":
            warn(f"{src}: no whole stride with every support on a plate; mass and COM constants "
                 f"from {len(wins)} whole step(s) instead", notes)
        m_forces = _com.mass_from_forces(t, fy_tot, wins)
        tds = {round(s.t_td, 9): s.foot for s in st_all if s.td_observed}
        if kind == "strides":
            over = f"{len(wins)} whole stride(s) of foot {wfoot}"
        else:
            over = "; ".join(f"the step {tds.get(round(a, 9), '?')} -> {tds.get(round(b, 9), '?')} "
                             f"(foot {tds.get(round(b, 9), '?')} leading)" for a, b in wins)
        over += f", {wins[0][0]:.3f}-{wins[-1][1]:.3f} s"
        try:
            diff = _com.check_mass(m_forces, mass_kg, src, warn_pct=mass_warn_pct,
                                   error_pct=mass_error_pct, notes=notes, over=over)
        except ValueError as exc:
            raise IngestError(src, str(exc).split(": ", 1)[1]) from None
    else:
        missing["mass_check"] = ("no whole step with every foot's force known (each foot on a "
                                 "plate or in the air): the stated mass is not checked")
    # 4. COM
    com_info: dict = {"window": None, "valid": None, "offset_rms_m": None, "mean_vx": None,
                      "drift_removed": None, "height_mode": None, "leg_length_hint_m": None,
                      "position_method": None, "pelvis": None}
    x = y = vx = vy = None
    valid = None
    in_valid = np.zeros(t.size, bool)
    if leg_length_m is not None:
        l0_hint = float(leg_length_m)
    elif height_m is not None:
        l0_hint = _com.leg_length_from_height(height_m, heel_m=heel_m)
    else:
        l0_hint = None
    if wins:
        a, b = wins[0][0], wins[-1][1]
        win_tds = [s for s in st_all if s.td_observed and a - 1e-9 <= s.t_td <= b + 1e-9]
        kin_in_window = any(not s.on_plate for s in win_tds)

        def cop_at_td(foot, t_td):
            s = min((s for s in plate_st if s.foot == foot and s.td_observed),
                    key=lambda s: abs(s.t_td - t_td))
            return cop[foot][heel[id(s)]]

        if kin_in_window:
            if pel is None:  # pragma: no cover - kinematic events need the pelvis markers
                raise IngestError(src, "contacts off the plates but no pelvis markers")
            px, tp = np.asarray(pel["x"], float), np.asarray(pel["t"], float)
            okp = np.isfinite(px)
            pxa, pxb = np.interp([a, b], tp[okp], px[okp])
            mean_vx = float((pxb - pxa) / (b - a))
            vx_from = "pelvis markers"
        elif kind == "strides":
            mean_vx = (cop_at_td(wfoot, b) - cop_at_td(wfoot, a)) / (b - a)
            vx_from = "COP at touchdown"
        else:
            first = min(win_tds, key=lambda s: abs(s.t_td - a))
            last = min(win_tds, key=lambda s: abs(s.t_td - b))
            mean_vx = (cop[last.foot][heel[id(last)]] - cop[first.foot][heel[id(first)]]) / (b - a)
            vx_from = "COP at touchdown"
        X, Y, vx, vy = _com.integrate_com(t, fx_tot, fy_tot, m_forces, (a, b), mean_vx)
        drift = None
        if kind == "strides" and len(wins) >= 2 and not kin_in_window:
            tk = np.array([w[0] for w in wins] + [wins[-1][1]])
            pk = np.array([cop_at_td(wfoot, tt) for tt in tk])
            ex = np.interp(tk, t, X) - pk
            ey = np.interp(tk, t, Y)
            cxk, cyk = ex - ex.mean(), ey - ey.mean()
            X = X - np.interp(t, tk, cxk)
            Y = Y - np.interp(t, tk, cyk)
            vx = vx - np.interp(t, 0.5 * (tk[1:] + tk[:-1]), np.diff(cxk) / np.diff(tk))
            vy = vy - np.interp(t, 0.5 * (tk[1:] + tk[:-1]), np.diff(cyk) / np.diff(tk))
            drift = {"x_m": float(np.ptp(cxk)), "y_m": float(np.ptp(cyk))}
            if max(drift.values()) > 0.02:
                warn(f"{src}: the doubly integrated COM wandered by {100 * drift['x_m']:.1f} cm (x) "
                     f"and {100 * drift['y_m']:.1f} cm (y) between strides; removed", notes)
        valid = [iv for iv in covered if iv[0] - 1e-9 <= a and b <= iv[1] + 1e-9]
        valid = valid[0] if valid else [a, b]
        in_valid = (t >= valid[0] - 1e-12) & (t <= valid[1] + 1e-12)
        loads = []
        for f in feet:
            mask = in_valid & (F[f]["fy"] >= max(threshold_n, load_fraction * bw))
            loads.append((mask, F[f]["fx"], F[f]["fy"], cop[f]))
        mode = ("leg_length" if l0_hint is not None else "grf") if com_height == "auto" else com_height
        if mode == "grf":
            cx, cy, rms = _com.locate_com(X, Y, loads)
        elif mode == "leg_length":
            if l0_hint is None:
                raise ValueError("com_height='leg_length' needs leg_length_m or height_m")
            pts = []
            for s in plate_st:
                r = st_ref.get((s.foot, s.i_td)) if events == "force" else None
                t0 = r.t_td if r is not None else s.t_td
                if s.td_observed and valid[0] - td_tol_s <= t0 <= valid[1] + td_tol_s:
                    pts.append((np.interp(t0, t, X), np.interp(t0, t, Y), cop[s.foot][heel[id(s)]]))
            cx, cy, rms = _com.locate_com_with_leg_length(X, Y, loads, pts, l0_hint)
        else:
            raise ValueError(f"com_height must be 'auto', 'grf' or 'leg_length', got {com_height!r}")
        method = "GRF line of action" + (" + leg length" if mode == "leg_length" else "")
        pelvis_info = None
        if pel is not None:
            tp = np.asarray(pel["t"], float)
            pxm = np.asarray(pel["x"], float) + (belt_speed * (tp - t[0]) if belt_speed else 0.0)
            pcx, pcy, prms, pn, pwin = _com.fit_com_offsets(t, X, Y, tp, pxm, pel["y"], valid)
            pelvis_info = {"source": pel.get("source"), "markers": list(pel["names"]),
                           "rms_mm": 1000.0 * prms, "n_samples": pn, "overlap_s": list(pwin),
                           "mean_height_m": float(np.nanmean(np.asarray(pel["y"], float)[
                               (tp >= pwin[0]) & (tp <= pwin[1])])),
                           "grf_offsets": {"cx_m": cx, "cy_m": cy, "line_of_action_rms_m": rms}}
            cx, cy = pcx, pcy
            method = "pelvis markers: " + ", ".join(pel["names"])
            rms = _com.line_of_action_rms(X, Y, loads, cx, cy)
        elif rms > 0.02:
            warn(f"{src}: the GRF lines of action miss the COM by {100 * rms:.1f} cm rms (real GRFs "
                 "point above the COM); COM placement approximate"
                 + ("" if mode == "leg_length" else ": give leg_length_m or height_m"), notes)
        x, y = X + cx, Y + cy
        com_info.update({"window": [a, b], "valid": valid, "offset_rms_m": rms,
                         "mean_vx": mean_vx, "mean_vx_from": vx_from, "height_mode": mode,
                         "drift_removed": drift, "leg_length_hint_m": l0_hint,
                         "position_method": method, "pelvis": pelvis_info})
    elif pel is not None:
        tp = np.asarray(pel["t"], float)
        x, vx = _smooth_path(tp, np.asarray(pel["x"], float), t)
        y, vy = _smooth_path(tp, np.asarray(pel["y"], float), t)
        if belt_speed:
            x, vx = x + belt_speed * t_rel, vx + belt_speed
        ok = np.isfinite(x)
        if ok.any():
            valid = [float(t[ok][0]), float(t[ok][-1])]
            in_valid = ok
            com_info.update({"valid": valid, "position_method": "pelvis markers (path, 6 Hz "
                             "low-pass): " + ", ".join(pel["names"]),
                             "pelvis": {"source": pel.get("source"), "markers": list(pel["names"])}})
        else:
            x = y = vx = vy = None
    if x is None:
        missing["com"] = ("no whole step with every foot's force known and no pelvis markers: no "
                          "COM path (touchdown angles, leg length eq. 4.1, stiffness, mu and COM "
                          "power need it)")
    # 5. per-stance quantities (plate stances only: their force and COP are measured)
    stance_rec = []
    for s in plate_st:
        rec = {"foot": s.foot, "t_td": s.t_td, "t_lo": s.t_lo, "complete": s.complete,
               "source": PLATES, "stance_time": s.duration if s.complete else None,
               "cop_td": float(cop[s.foot][heel[id(s)]]) if s.td_observed else None,
               "cop_lo": float(cop[s.foot][toe[id(s)]]) if s.lo_observed else None,
               "cop_travel_lab": float(F[s.foot]["cop_x"][toe[id(s)]] - F[s.foot]["cop_x"][heel[id(s)]])
               if s.complete else None,
               "peak_fy": float(F[s.foot]["fy"][s.i_td:s.i_lo + 1].max()) if s.complete else None}
        rec["cop_displacement"] = (rec["cop_lo"] - rec["cop_td"]) if s.complete else None
        r = st_ref.get((s.foot, s.i_td)) if events == "force" else None
        t0 = r.t_td if r is not None else s.t_td
        rec["t_td_zero"] = t0
        if x is not None and s.td_observed and valid[0] - td_tol_s <= t0 <= valid[1] + td_tol_s:
            xt, yt = np.interp(t0, t, x), np.interp(t0, t, y)
            if np.isfinite(xt) and np.isfinite(yt):
                p0 = cop[s.foot][heel[id(s)]]
                rec["l0_eq41"] = rg.leg_length_eq41(xt, yt, p0)
                rec["theta_td"] = float(math.atan2(p0 - xt, yt))
        if x is not None and s.lo_observed:
            r_lo = r.t_lo if r is not None else s.t_lo
            if valid[0] - td_tol_s <= r_lo <= valid[1] + td_tol_s:
                xt, yt = np.interp(r_lo, t, x), np.interp(r_lo, t, y)
                if np.isfinite(xt) and np.isfinite(yt):
                    rec["theta_lo"] = float(math.atan2(xt - cop[s.foot][toe[id(s)]], yt))
                    # COM-to-COP distance at lift-off (eq. 4.1 at LO): a SLIP leg lifts off
                    # at its rest length, a human one often longer (push-off)
                    rec["leg_length_lo"] = float(math.hypot(xt - cop[s.foot][toe[id(s)]], yt))
        stance_rec.append((s, rec))
    # steps: keyed by the leading leg
    step_rec = []
    for stp in pair_steps(st_all):
        j, i = stp.leading, stp.trailing
        source = _source(j, i)
        length, length_from = _length(j, i)
        step_rec.append({"leading": j.foot, "trailing": i.foot, "t": j.t_td, "source": source,
                         "step_time": stp.step_time,
                         "double_support": stp.double_support if source == PLATES else None,
                         "step_length": length, "step_length_from": length_from})
    # single support of foot f: LO of the other foot to its next TD
    ss_rec = []
    for f in feet:
        other = sorted([s for s in st_all if s.foot != f], key=lambda s: s.t_td)
        for p, q in zip(other[:-1], other[1:]):
            if p.lo_observed and q.td_observed:
                ss_rec.append({"foot": f, "t0": p.t_lo, "t1": q.t_td, "source": _source(p, q),
                               "single_support": q.t_td - p.t_lo})
    stride_rec = []
    for f in feet:
        tds = sorted([s for s in st_all if s.foot == f and s.td_observed], key=lambda s: s.t_td)
        for p, q in zip(tds[:-1], tds[1:]):
            length, length_from = _length(q, p)
            stride_rec.append({"foot": f, "t0": p.t_td, "t1": q.t_td, "stride_time": q.t_td - p.t_td,
                               "stride_length": length, "stride_length_from": length_from,
                               "source": _source(p, q)})
    if x is not None:
        for r in stride_rec:
            if _inside([valid], r["t0"], r["t1"]):
                m = (t >= r["t0"]) & (t <= r["t1"])
                r["com_excursion"] = float(np.nanmax(y[m]) - np.nanmin(y[m]))
    apex = []
    if x is not None:
        for r in ss_rec:
            if _inside([valid], r["t0"], r["t1"]):
                m = (t >= r["t0"]) & (t <= r["t1"]) & np.isfinite(y)
                if m.sum() > 2:
                    k = np.flatnonzero(m)[np.argmax(y[m])]
                    apex.append(float(math.hypot(vx[k], vy[k])))
    # walking speed from the pelvis markers over the plate contacts (mean pelvis velocity)
    speed_markers = None
    complete_plate = [s for s in plate_st if s.complete]
    if pel is not None and complete_plate:
        a_ = min(s.t_td for s in complete_plate)
        b_ = max(s.t_lo for s in complete_plate)
        px, tp = np.asarray(pel["x"], float), np.asarray(pel["t"], float)
        okp = np.isfinite(px)
        if okp.sum() >= 2 and tp[okp][0] <= a_ + 1e-9 and tp[okp][-1] >= b_ - 1e-9:
            xa, xb = np.interp([a_, b_], tp[okp], px[okp])
            speed_markers = {"value_mps": float((xb - xa) / (b_ - a_)) + (belt_speed or 0.0),
                             "window_s": [float(a_), float(b_)], "markers": list(pel["names"])}
    # regression samples and curves, per foot
    samples, curves = {}, {}
    for f in feet:
        rows = {"force": [], "length": [], "dp": [], "dth": []}
        cv = {"fx": [], "fy": [], "power": [], "power_y": [], "stance_time": []}
        for s, rec in stance_rec:
            if s.foot != f or not s.complete:
                continue
            sl = slice(s.i_td, s.i_lo + 1)
            cv["fx"].append(rg.resample_stance(t[sl], F[f]["fx"][sl], s.t_td, s.t_lo, n_curve))
            cv["fy"].append(rg.resample_stance(t[sl], F[f]["fy"][sl], s.t_td, s.t_lo, n_curve))
            cv["stance_time"].append(s.duration)
            if x is not None and _inside([valid], s.t_td, s.t_lo) and np.isfinite(vx[sl]).all():
                pw = F[f]["fx"][sl] * vx[sl] + F[f]["fy"][sl] * vy[sl]
                cv["power"].append(rg.resample_stance(t[sl], pw, s.t_td, s.t_lo, n_curve))
                cv["power_y"].append(rg.resample_stance(t[sl], F[f]["fy"][sl] * vy[sl], s.t_td,
                                                        s.t_lo, n_curve))
        for s, rec in stance_rec:
            if s.foot != f or "l0_eq41" not in rec:
                continue
            idx = np.arange(s.i_td, s.i_lo + 1)
            idx = idx[in_valid[idx] & (F[f]["fy"][idx] >= max(threshold_n, load_fraction * bw))
                      & np.isfinite(x[idx]) & np.isfinite(y[idx])]
            if idx.size < 5:
                continue
            dx = x[idx] - cop[f][idx]
            rows["force"].append(np.hypot(F[f]["fx"][idx], F[f]["fy"][idx]))
            rows["length"].append(np.hypot(dx, y[idx]))
            i0, i1 = heel[id(s)], toe[id(s)]
            jdx = idx[(idx >= i0) & (idx <= i1)]
            th0 = math.atan2(x[i0] - cop[f][i0], y[i0])
            rows["dp"].append(cop[f][jdx] - cop[f][i0])
            rows["dth"].append(np.arctan2(x[jdx] - cop[f][jdx], y[jdx]) - th0)
        samples[f] = {k: (np.concatenate(v) if v else np.array([])) for k, v in rows.items()}
        curves[f] = cv
    com = dict(com_info)
    com.update({"t": t, "x": x, "y": y, "vx": vx, "vy": vy})
    return {"source": src, "feet": feet, "stances": [r for _, r in stance_rec], "steps": step_rec,
            "single_support": ss_rec, "strides": stride_rec, "apex_speed": apex,
            "samples": samples, "curves": curves, "notes": notes, "missing": missing,
            "mass_from_forces_kg": m_forces, "mass_diff_pct": diff,
            "mass_windows": {"kind": kind, "foot": wfoot, "windows": [list(w) for w in wins]},
            "com": com, "speed_markers": speed_markers, "kinematic_events": kin_info,
            "covered": covered, "stance_objects": st_all,
            "forces": {f: {"fx": F[f]["fx"], "fy": F[f]["fy"], "cop_x": cop[f]} for f in feet},
            "contacts": table.attrs.get("contacts")}
