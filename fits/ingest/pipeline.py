"""Lab files -> a SUBJECT (SPEC sec. 9), the way thesis sec. 4.1 preprocesses data.

Pipeline (:func:`ingest`; one trial = one force file with its ExternalLoads and markers):

1. read the forces into the tidy per-foot table (:mod:`.trial`: .mot + .xml, .c3d plates with
   the plate-to-foot assignment from the foot markers, .csv); treadmill: foot-frame COP = lab
   COP + belt_speed * t;
2. analyse each trial (:func:`.analysis.analyse_table`): plate stances, contacts off the plates
   from the markers (Zeni et al. 2008), steps keyed by the leading leg, mass check and COM where
   a whole step is covered, leg length (eq. 4.1), touchdown angles, stiffness, mu;
3. pool the trials into one subject (:func:`.pool.subject_from_analyses`): targets with their
   spread and source, GRF curves per leg, and every quantity the files cannot give listed as
   missing with the reason.

The result is a SUBJECT that ``Subject``, ``slipfit fit`` and ``slipfit cohort`` take as it is.
"""
from __future__ import annotations

import copy
from typing import Iterable, Mapping

import numpy as np

from slipfit.models import plausibility
from slipfit.models.jsonio import write_json

from . import regressions as rg
from .analysis import analyse_table
from .errors import IngestError
from .events import detect_stances
from .io import foot_arrays
from .io.table import Frame
from .pool import subject_from_analyses
from .trial import TrialFiles, markers_for, read_trial_forces

__all__ = ["IngestError", "analyse_table", "cop_travel_vs_threshold", "fit_subject",
           "grf_from_gait_cycle_pct", "ingest", "ingest_table", "subject_from_analyses",
           "write_subject"]


def ingest(files: Iterable, mass_kg: float, *, belt_speed: float | None = None,
           leg_length_m: float | None = None, height_m: float | None = None,
           heel_m: float = 0.0, threshold_n: float = 20.0, off_threshold_n: float | None = None,
           min_stance_s: float = 0.1, refine_events: bool = False, events: str = "force",
           frame: Frame | None = None, columns: Mapping | None = None,
           subject_id: str | None = None, leg_length_source: str = "auto",
           mass_warn_pct: float = 1.0, mass_error_pct: float = 10.0, com_height: str = "auto",
           cop_points: str = "heel", plates=None, kinematic_events: bool = True,
           calibrate_events: bool = True, return_analyses: bool = False):
    """Lab files -> subject dict (SPEC sec. 9), all values SI.

    Parameters
    ----------
    files : paths
        Force files (.mot/.sto, .c3d, .csv) plus optional OpenSim ExternalLoads .xml files (one
        for all or one per force file in the same order) and .trc marker files.  A .c3d brings
        its own markers.  Markers give the walking speed and the COM constants (pelvis: ASIS,
        PSIS or sacrum), the contacts off the plates (heel and toe markers, Zeni et al. 2008)
        and, for a .c3d, which foot loaded which plate.
    mass_kg : float
        Body mass; checked against the mean vertical force where a whole step is on plates.
    belt_speed : float, m/s
        A treadmill trial.
    leg_length_m, height_m, heel_m : float, m
        Leg length l0 (else eq. 4.1 from the data, else Winter's 0.530 height + heel).
    plates : list or dict, optional
        Feet of the .c3d plates (``["R", "L"]`` = plate 1 R, plate 2 L) instead of the markers.
    kinematic_events, calibrate_events : bool
        Use the foot markers for contacts off the plates; shift those events by their mean
        offset from the plate events of the same trial.
    return_analyses : bool
        Return ``(subject, analyses)`` (the per-trial records, e.g. for plots).

    Raises :class:`IngestError` (a ValueError, one line naming the file, the foot and the
    reason) for files that cannot give a subject.
    """
    tf = TrialFiles.sort(files)
    if not (isinstance(mass_kg, (int, float)) and not isinstance(mass_kg, bool) and mass_kg > 0):
        raise ValueError(f"mass_kg must be a positive number of kg, got {mass_kg!r}")
    if belt_speed is not None:
        plausibility.raise_errors(plausibility.check_belt_speed(belt_speed, "belt_speed"))
    notes: list[str] = []
    settings = {"threshold_n": threshold_n,
                "off_threshold_n": 0.5 * threshold_n if off_threshold_n is None else off_threshold_n,
                "min_stance_s": min_stance_s, "refine_events": refine_events, "events": events,
                "belt_speed_mps": belt_speed, "com_height": com_height, "cop_points": cop_points,
                "external_loads": [str(x) for x in tf.external_loads],
                "markers": [str(x) for x in tf.markers], "plates": plates,
                "kinematic_events": kinematic_events, "calibrate_events": calibrate_events}
    analyses = []
    for f in tf.force:
        table, own = read_trial_forces(f, tf, plates=plates, frame=frame, columns=columns,
                                       threshold_n=threshold_n, min_stance_s=min_stance_s)
        markers = markers_for(table, own, tf.markers, frame=frame, notes=notes)
        analyses.append(analyse_table(
            table, mass_kg, markers=markers, kinematic_events=kinematic_events,
            calibrate_events=calibrate_events, belt_speed=belt_speed, leg_length_m=leg_length_m,
            threshold_n=threshold_n, off_threshold_n=off_threshold_n, min_stance_s=min_stance_s,
            refine_events=refine_events, events=events, mass_warn_pct=mass_warn_pct,
            mass_error_pct=mass_error_pct, height_m=height_m, heel_m=heel_m,
            com_height=com_height, cop_points=cop_points))
    legs = {tuple(a["feet"]) for a in analyses}
    if len(legs) != 1:
        raise ValueError(f"the files name different feet: {sorted(legs)}")
    subject = subject_from_analyses(analyses, mass_kg, subject_id=subject_id or tf.force[0].stem,
                                    leg_length_m=leg_length_m, height_m=height_m, heel_m=heel_m,
                                    leg_length_source=leg_length_source, notes=notes,
                                    settings=settings)
    # the ranges of walking (a treadmill recording without its belt speed, steps no walker has)
    subject["provenance"]["warnings"] += [plausibility.warning_text([w]) for w in
                                          plausibility.raise_errors(
                                              plausibility.check_recording(subject, belt_speed))]
    return (subject, analyses) if return_analyses else subject


def ingest_table(table, mass_kg: float, *, subject_id: str = "subject",
                 leg_length_m: float | None = None, height_m: float | None = None, **kwargs) -> dict:
    """:func:`ingest` for a force table already in memory (tests, custom readers)."""
    an = analyse_table(table, mass_kg, leg_length_m=leg_length_m, height_m=height_m, **kwargs)
    settings = {k: v for k, v in kwargs.items() if k not in ("markers", "pelvis")}
    return subject_from_analyses([an], mass_kg, subject_id=subject_id, leg_length_m=leg_length_m,
                                 height_m=height_m, settings=settings)


def cop_travel_vs_threshold(table, belt_speed: float | None,
                            thresholds=(5.0, 10.0, 20.0, 50.0, 100.0)) -> list[dict]:
    """COP travel per stance p(LO) - p(TD) (lab and belt frame) against the force threshold."""
    t, F = foot_arrays(table)
    out = []
    for thr in thresholds:
        for foot, a in F.items():
            ss = [s for s in detect_stances(t, a["fy"], foot=foot, on_n=thr) if s.complete]
            lab = [a["cop_x"][s.i_lo] - a["cop_x"][s.i_td] for s in ss]
            belt = [l + (belt_speed or 0.0) * (t[s.i_lo] - t[s.i_td]) for l, s in zip(lab, ss)]
            out.append({"threshold_n": thr, "foot": foot, "n": len(ss),
                        "stance_time": rg.mean_sd([s.duration for s in ss])[:2],
                        "lab": rg.mean_sd(lab)[:2], "belt": rg.mean_sd(belt)[:2]})
    return out


def grf_from_gait_cycle_pct(pct, fx, fy, *, unit: str = "N", stance_end_pct: float | None = None,
                            stride_time_s: float | None = None) -> dict:
    """A subject ``grf`` entry from curves published on a % gait-cycle axis (e.g. Chien).

    Returns ``{"t": pct, "fx", "fy", "unit", "axis": "gait_cycle_pct"}``; metrics then drop
    the stance-time factor of the adjusted R^2 (SPEC sec. 7).  With ``stance_end_pct`` the
    curve is cut at lift-off; with ``stride_time_s`` a seconds axis ``t_s`` is added too.
    """
    pct = np.asarray(pct, float)
    fx = np.asarray(fx, float)
    fy = np.asarray(fy, float)
    if not (pct.shape == fx.shape == fy.shape) or pct.ndim != 1 or pct.size < 3:
        raise ValueError("pct, fx and fy must be 1-D arrays of one length >= 3")
    if not np.all(np.isfinite(pct)) or not np.all(np.isfinite(fx)) or not np.all(np.isfinite(fy)):
        raise ValueError("gait-cycle curves contain non-finite values")
    if np.any(np.diff(pct) <= 0):
        raise ValueError("the % gait-cycle axis must be strictly increasing")
    if pct[0] < -1e-9 or pct[-1] > 100 + 1e-9:
        raise ValueError("the % gait-cycle axis must lie in [0, 100]")
    if unit not in ("N", "BW"):
        raise ValueError(f"unit must be 'N' or 'BW', got {unit!r}")
    if stance_end_pct is not None:
        keep = pct <= stance_end_pct + 1e-9
        pct, fx, fy = pct[keep], fx[keep], fy[keep]
    out = {"t": pct.tolist(), "fx": fx.tolist(), "fy": fy.tolist(), "unit": unit,
           "axis": "gait_cycle_pct"}
    if stride_time_s is not None:
        out["t_s"] = (pct / 100.0 * stride_time_s).tolist()
    return out


def fit_subject(subject: Mapping, *, targets: Iterable[str] | None = None, power: bool = False,
                symmetric: bool = False) -> dict:
    """A narrower fit input from an :func:`ingest` result (which is itself a valid SUBJECT).

    Returned (a new dict; the input is not altered): the subject with ``targets`` (and their
    ``spread``) cut to the names in ``targets`` (``cadence`` selects ``step_frequency``), with
    ``power=True`` the COM power per leg (``provenance.com_power``: ``p``, ``p_vertical`` in W)
    as the subject's ``power`` curves (fitted then), and with ``symmetric=True`` every per-leg
    parameter averaged over the legs (a symmetric model takes one value)."""
    out = copy.deepcopy(dict(subject))
    if targets is not None:
        keep = set(targets)
        if "cadence" in keep:
            keep.add("step_frequency")
        for key in ("targets", "spread"):
            if isinstance(out.get(key), Mapping):
                out[key] = {n: v for n, v in out[key].items() if n in keep}
    if power:
        pw = ((subject.get("provenance") or {}).get("com_power") or {})
        curves = {leg: {k: copy.deepcopy(c[k]) for k in ("t", "p", "p_vertical", "unit", "axis")
                        if k in c} for leg, c in pw.items()}
        if curves:
            out["power"] = curves
    if symmetric and isinstance(out.get("params"), Mapping):
        out["params"] = {n: (float(np.mean(list(v.values()))) if isinstance(v, Mapping) else v)
                         for n, v in out["params"].items()}
    return out


def write_subject(subject: dict, path) -> None:
    write_json(path, subject)
