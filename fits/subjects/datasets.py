"""Built-in data sets transcribed from the dissertation (package data in ``slipfit.fits.subjects.data``).

- :func:`stroke_table`, :func:`stroke_cohort`: the 15 chronic stroke survivors of Tables 4.1 and
  4.2 (thesis sec. 4.1, pp. 82 and 87).
- :func:`thesis_errors`, :func:`thesis_error_tables`: the thesis' own model errors, Tables 4.3-4.6.
- :func:`heeled_literature`, :func:`literature_subject`: heeled/barefoot gait values the thesis
  quotes from Chien, Shang, Esenyel and Jung (chapter 3).
- :func:`thesis_heeled_results`: the thesis' fitted heeled/barefoot parameters, Tables 3.2-3.7 and
  Figs. 3.10, 3.12.

Every table keeps the source's values, also the inconsistent ones (``fits/subjects/data/README.md``);
:func:`stroke_cohort` records per-subject inconsistency flags in ``Subject.provenance``.
"""
from __future__ import annotations

import io
import math
from importlib import resources
from typing import Any

import pandas as pd

from slipfit.models.plausibility import stride_of_targets

from .subject import Subject
from .targets import TARGET_KINDS

DATA_PACKAGE = "slipfit.fits.subjects.data"
THESIS = "reference/thesis.txt (dissertation)"

#: Where each file comes from: thesis table, section, page and the lines of thesis.txt.
PROVENANCE: dict[str, dict[str, Any]] = {
    "stroke_demographics.csv": {"table": "4.1", "section": "4.1", "page": 82, "lines": "2994-3015"},
    "stroke_gait.csv": {"table": "4.2", "section": "4.1", "page": 87, "lines": "3182-3206"},
    "errors_omega1_cum.csv": {"table": "4.3", "section": "4.3.1", "lines": "3375-3397"},
    "errors_omega2_cum.csv": {"table": "4.4", "section": "4.3.1", "lines": "3399-3421"},
    "errors_omega1_sim.csv": {"table": "4.5", "section": "4.3.1", "lines": "3429-3451"},
    "errors_omega2_sim.csv": {"table": "4.6", "section": "4.3.1", "lines": "3453-3475"},
    "heeled_literature.csv": {"table": None, "section": "3.4", "lines": "per row (thesis_line)"},
    "heeled_model_results.csv": {"table": "3.2-3.7, Fig. 3.10, 3.12", "section": "3.4",
                                 "lines": "2033-2036, 2114-2118, 2185-2400"},
}

LAWS = ("omega1", "omega2")
ERROR_KINDS = ("cum", "sim")
#: The thesis' error tables of each COP law it fitted (sec. 4.3.1), and the law of its headline
#: result (Table 4.6), which a variant without tables of its own is compared with.
THESIS_TABLES = {"omega1": {"cum": "Table 4.3", "sim": "Table 4.5"},
                 "omega2": {"cum": "Table 4.4", "sim": "Table 4.6"}}
THESIS_HEADLINE_LAW = "omega2"
STROKE_LEGS = ("MP", "LP")

#: Nominal scale for literature sources that state no subject mass / leg length.
NOMINAL_MASS_KG = 60.0
NOMINAL_LEG_LENGTH_M = 1.0
NOMINAL_NOTE = ("mass not stated in the thesis for this source: nominal 60 kg (affects forces and "
                "power only); leg length nominal 1.0 m as the thesis assumes for its chapter-3 "
                "model speeds (thesis.txt line 2468: 'considering lo = 1m')")


def _text(name: str) -> str:
    return resources.files(DATA_PACKAGE).joinpath(name).read_text(encoding="utf-8")


def _csv(name: str, **kw) -> pd.DataFrame:
    return pd.read_csv(io.StringIO(_text(name)), **kw)


def data_files() -> list[str]:
    """Names of the package data files."""
    return sorted(p.name for p in resources.files(DATA_PACKAGE).iterdir()
                  if p.name.endswith((".csv", ".json", ".md")))


def data_readme() -> str:
    """The data README (sources, column meanings, known inconsistencies)."""
    return _text("README.md")


# ---------------------------------------------------------------------- stroke cohort
def stroke_table() -> pd.DataFrame:
    """Tables 4.1 and 4.2 merged on ``subject`` (1-15), values as printed.

    Columns: subject, gender, age, mass_kg, affected_side, leg_length_m_t41 (Table 4.1),
    apex_speed_mps (Table 4.1), speed_mps (Table 4.2 v_avg), leg_length_m (Table 4.2),
    td_angle_rad_MP/LP, single_stance_s_MP/LP, double_stance_s_LP_MP/MP_LP,
    step_length_m_LP_MP/MP_LP, cadence_spm_MP/LP.  "LP_MP" = the step from LP to MP = MP leading.
    """
    demo = _csv("stroke_demographics.csv").rename(columns={"leg_length_m": "leg_length_m_t41"})
    gait = _csv("stroke_gait.csv")
    return demo.merge(gait, on="subject", how="inner", validate="one_to_one")


def stroke_subject_id(n: int) -> str:
    """Subject id of thesis subject ``n`` (1-15) in :func:`stroke_cohort`."""
    return f"stroke_{int(n):02d}"


def _stroke_flags(r: pd.Series) -> tuple[list[str], dict[str, Any]]:
    """Inconsistency flags of one subject (see the data README), and the numbers behind them."""
    flags: list[str] = []
    ss = {"MP": r.single_stance_s_MP, "LP": r.single_stance_s_LP}
    ds = {"MP": r.double_stance_s_LP_MP, "LP": r.double_stance_s_MP_LP}   # keyed by leading leg
    sl = {"MP": r.step_length_m_LP_MP, "LP": r.step_length_m_MP_LP}
    # step j leading starts at TD of the other leg i: double support (i leading) + single support i
    step_time = {"MP": ds["LP"] + ss["LP"], "LP": ds["MP"] + ss["MP"]}
    length, stride_time, _ = stride_of_targets(
        {"step_length": sl, "single_support": ss, "double_support": ds}, STROKE_LEGS)
    implied = length / stride_time
    speed_dev = implied / r.speed_mps - 1.0
    cad_dev = {leg: 60.0 / step_time[leg] / r[f"cadence_spm_{leg}"] - 1.0 for leg in STROKE_LEGS}
    td = {"MP": r.td_angle_rad_MP, "LP": r.td_angle_rad_LP}
    reach = {leg: 2 * r.leg_length_m * math.sin(td[leg]) for leg in STROKE_LEGS}
    if abs(speed_dev) > 0.05:
        flags.append("speed_inconsistent_with_steps")
    if abs(r.apex_speed_mps / r.speed_mps - 1.0) > 1.0 or abs(r.speed_mps / r.apex_speed_mps - 1.0) > 1.0:
        flags.append("apex_speed_t41_vs_speed_t42_suspect_swap")
    if abs(r.leg_length_m - r.leg_length_m_t41) > 1e-9:
        flags.append("leg_length_differs_t41_t42")
    if any(abs(v) > 0.02 for v in cad_dev.values()):
        flags.append("cadence_inconsistent_with_support_times")
    if any(v < 0.08 for v in td.values()):
        flags.append("very_small_td_angle")
    if any(sl[leg] > reach[leg] for leg in STROKE_LEGS):
        flags.append("step_exceeds_fixed_pivot_reach")
    if any(v > 2 * r.leg_length_m * math.sin(math.pi / 4) for v in sl.values()):
        flags.append("step_exceeds_2l0_sin45")
    checks = {
        "implied_speed_mps": float(implied),
        "implied_speed_rel_dev": float(speed_dev),
        "step_time_s_from_supports": {k: float(v) for k, v in step_time.items()},
        "cadence_rel_dev_from_supports": {k: float(v) for k, v in cad_dev.items()},
        "fixed_pivot_reach_m": {k: float(v) for k, v in reach.items()},
        "steps_exceeding_fixed_pivot_reach": [leg for leg in STROKE_LEGS if sl[leg] > reach[leg]],
    }
    return flags, checks


def stroke_cohort() -> list[Subject]:
    """The 15 stroke survivors as :class:`Subject` objects (legs ["MP", "LP"]).

    Targets (SI): single_support {MP, LP} (s); double_support and step_length keyed by the LEADING
    leg (MP = Table 4.2's "LP-MP" column); cadence {MP, LP} in steps/min, also keyed by the
    leading leg (60 / cadence_MP equals double_stance(LP leading) + single_stance(LP) in Table
    4.2).  speed_mps is Table 4.2's v_avg, mass Table 4.1's, leg length Table 4.2's (the
    thesis non-dimensionalised Table 4.2 with its own l0, line 3159).  theta_td {MP, LP}: the
    measured touchdown angles (rad, Table 4.2), a target (data), and the same values in params
    (start values); model: {"legs": ["MP", "LP"], "symmetric": false}.  speed_mps is the
    WALKING speed, a datum of every fit (``walking_speed`` option); several subjects' speeds
    contradict their own steps (README; the flags say which), which the errors then show.
    Table 4.1's apex speed and leg length, demographics and inconsistency flags go into
    provenance.
    """
    subjects = []
    for _, r in stroke_table().iterrows():
        n = int(r.subject)
        flags, checks = _stroke_flags(r)
        subjects.append(Subject(
            id=stroke_subject_id(n),
            mass_kg=float(r.mass_kg),
            leg_length_m=float(r.leg_length_m),
            legs=STROKE_LEGS,
            speed_mps=float(r.speed_mps),
            targets={
                "single_support": {"MP": float(r.single_stance_s_MP), "LP": float(r.single_stance_s_LP)},
                "double_support": {"MP": float(r.double_stance_s_LP_MP), "LP": float(r.double_stance_s_MP_LP)},
                "step_length": {"MP": float(r.step_length_m_LP_MP), "LP": float(r.step_length_m_MP_LP)},
                "cadence": {"MP": float(r.cadence_spm_MP), "LP": float(r.cadence_spm_LP)},
                # measured (Table 4.2): data, not start values (issue 12)
                "theta_td": {"MP": float(r.td_angle_rad_MP), "LP": float(r.td_angle_rad_LP)},
            },
            model={"legs": list(STROKE_LEGS), "symmetric": False},
            params={"td_angle": {"MP": float(r.td_angle_rad_MP), "LP": float(r.td_angle_rad_LP)}},
            provenance={
                "source": f"{THESIS}, sec. 4.1, Table 4.1 (p. 82, lines 2994-3015) and "
                          "Table 4.2 (p. 87, lines 3182-3206); SWIFT CAST trial",
                "thesis_subject": n,
                "gender": str(r.gender), "age": int(r.age), "affected_side": str(r.affected_side),
                "apex_speed_mps_table_4_1": float(r.apex_speed_mps),
                "leg_length_m_table_4_1": float(r.leg_length_m_t41),
                "leg_length_source": "Table 4.2",
                "keying": "double_support, step_length, cadence keyed by the leading leg; "
                          "Table 4.2 'LP-MP' = MP leading",
                "flags": flags,
                "checks": checks,
            },
        ))
    return subjects


# ---------------------------------------------------------------------- thesis errors
def thesis_errors(law: str = "omega2", kind: str = "sim") -> pd.DataFrame:
    """Tables 4.3-4.6 as printed: ``law`` in {"omega1", "omega2"}, ``kind`` in {"cum", "sim"}.

    Columns: subject, d_MP, d_LP, sl_MP_LP, sl_LP_MP, ss_MP, ss_LP, ds_MP_LP, ds_LP_MP,
    td_angle_err_MP, td_angle_err_LP (errors in %), k_MP, k_LP (the model's k~, not errors).
    "sl_LP_MP" = the step from LP to MP = MP leading.
    """
    if law not in LAWS:
        raise ValueError(f"law = {law!r}; choose one of {LAWS}")
    if kind not in ERROR_KINDS:
        raise ValueError(f"kind = {kind!r}; choose one of {ERROR_KINDS}")
    df = _csv(f"errors_{law}_{kind}.csv")
    df.attrs["provenance"] = {"file": f"errors_{law}_{kind}.csv", **PROVENANCE[f"errors_{law}_{kind}.csv"]}
    return df


def thesis_error_tables(law: str = "omega2", kind: str = "sim") -> dict[str, dict[str, Any]]:
    """Tables 4.3-4.6 as errors tables ``{stroke id: {output: {leg: %}}}`` keyed like
    :func:`slipfit.fits.fitting.metrics.errors_table` (leading leg for step_length/double_support):
    step_length, single_support, double_support, cop_displacement (d), theta_td (td_angle_err).
    The k~ columns are left out (they are parameters, not errors)."""
    df = thesis_errors(law, kind)
    out = {}
    for _, r in df.iterrows():
        out[stroke_subject_id(int(r.subject))] = {
            "step_length": {"MP": float(r.sl_LP_MP), "LP": float(r.sl_MP_LP)},
            "single_support": {"MP": float(r.ss_MP), "LP": float(r.ss_LP)},
            "double_support": {"MP": float(r.ds_LP_MP), "LP": float(r.ds_MP_LP)},
            "cop_displacement": {"MP": float(r.d_MP), "LP": float(r.d_LP)},
            "theta_td": {"MP": float(r.td_angle_err_MP), "LP": float(r.td_angle_err_LP)},
        }
    return out


# ---------------------------------------------------------------------- heeled gait literature
def _cell(v: Any) -> Any:
    """A CSV cell: float if it is one number, else the text (lists like "1.1,1.3", ranges)."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None
    s = str(v).strip()
    if s == "":
        return None
    try:
        return float(s)
    except ValueError:
        return s


def heeled_literature() -> pd.DataFrame:
    """Heeled / barefoot values quoted in chapter 3, one row per (source, quantity).

    Columns: source, condition, heel_height_m, speed_mps, quantity, value, spread, unit,
    thesis_line, note.  Single numbers are floats; multi-valued cells ("0.03,0.06,0.082",
    "1.0-1.3") stay text; empty cells are None.
    """
    df = _csv("heeled_literature.csv", dtype=str, keep_default_na=False)
    for col in ("heel_height_m", "speed_mps", "value", "spread"):
        df[col] = pd.Series([_cell(v) for v in df[col]], index=df.index, dtype=object)
    df["thesis_line"] = df["thesis_line"].astype(int)
    df["note"] = pd.Series([v if v else None for v in df["note"]], index=df.index, dtype=object)
    df.attrs["provenance"] = {"file": "heeled_literature.csv", **PROVENANCE["heeled_literature.csv"]}
    return df


def literature_sources() -> list[tuple[str, str]]:
    """The (source, condition) pairs :func:`literature_subject` accepts."""
    df = heeled_literature()
    return sorted(set(zip(df.source, df.condition)))


def _numbers(cell: Any) -> list[float]:
    if cell is None:
        return []
    if isinstance(cell, float):
        return [cell]
    return [float(x) for x in str(cell).replace("-", ",").split(",") if x.strip()]


def literature_subject(source: str, condition: str | None = None,
                       speed_mps: float | None = None) -> Subject:
    """A symmetric subject (legs ["R", "L"]) with the targets one source reports.

    Quantities that are outputs (single/double_support_pct, stride_length, cadence,
    cop_displacement) become targets (per-leg ones for both legs); mass and leg length come from
    the source's rows where the thesis quotes them (Chien: 50 kg, 0.9972 m, line 2124; Jung:
    80 kg, 1 m, line 2537), else nominal (:data:`NOMINAL_MASS_KG`, :data:`NOMINAL_LEG_LENGTH_M`,
    recorded in provenance).  Other rows (heel heights studied, Shang's "67 cm" gait line whose
    unit is doubtful) go to provenance only.  ``speed_mps`` picks one of several speeds (Jung).
    """
    df = heeled_literature()
    rows = df[df.source == source]
    if rows.empty:
        raise ValueError(f"source = {source!r} unknown; known: {literature_sources()}")
    if condition is None:
        conds = sorted(set(rows.condition))
        if len(conds) != 1:
            raise ValueError(f"source {source!r} has conditions {conds}: give condition")
        condition = conds[0]
    rows = rows[rows.condition == condition]
    if rows.empty:
        raise ValueError(f"condition = {condition!r} unknown for {source!r}; known: {literature_sources()}")

    legs = ("R", "L")
    targets: dict[str, Any] = {}
    spreads: dict[str, Any] = {}
    lines: dict[str, int] = {}
    other: list[dict[str, Any]] = []
    mass = leg = None
    for _, r in rows.iterrows():
        q = r.quantity
        lines[q] = int(r.thesis_line)
        if q == "mass":
            mass = float(r.value)
        elif q == "leg_length":
            leg = float(r.value)
        elif q in TARGET_KINDS and isinstance(r.value, float):
            targets[q] = {l: r.value for l in legs} if TARGET_KINDS[q][1] else r.value
            if r.spread is not None:
                spreads[q] = r.spread
        else:
            other.append({k: r[k] for k in ("quantity", "value", "unit", "heel_height_m",
                                             "speed_mps", "thesis_line", "note")})

    speeds = sorted({v for c in rows.speed_mps for v in _numbers(c)
                     if not (isinstance(c, str) and "-" in c)})
    if speed_mps is None:
        if len(speeds) > 1:
            raise ValueError(f"{source} {condition} has speeds {speeds} m/s: give speed_mps")
        speed = speeds[0] if speeds else None
    else:
        if speeds and not any(abs(speed_mps - s) < 1e-9 for s in speeds):
            raise ValueError(f"speed_mps = {speed_mps!r} not among {source}'s speeds {speeds}")
        speed = float(speed_mps)

    heels = sorted({v for c in rows.heel_height_m for v in _numbers(c)})
    nominal = {}
    if mass is None:
        mass = NOMINAL_MASS_KG
        nominal["mass_kg"] = NOMINAL_MASS_KG
    if leg is None:
        leg = NOMINAL_LEG_LENGTH_M
        nominal["leg_length_m"] = NOMINAL_LEG_LENGTH_M
    prov: dict[str, Any] = {
        "source": f"{source} ({condition}), as quoted in {THESIS} ch. 3 (sec. 3.4)",
        "thesis_lines": lines,
        "heel_height_m": heels[0] if len(heels) == 1 else heels,
        "spread": spreads,
        "other_values": other,
    }
    if nominal:
        prov["nominal"] = nominal
        prov["nominal_note"] = NOMINAL_NOTE
    sid = f"{source.lower()}_{condition}" + (f"_{speed:g}mps" if speed_mps is not None else "")
    return Subject(id=sid, mass_kg=mass, leg_length_m=leg, legs=legs, speed_mps=speed,
                   targets=targets, model={"legs": list(legs), "symmetric": True}, provenance=prov)


def thesis_heeled_results() -> pd.DataFrame:
    """The thesis' fitted heeled / barefoot parameters (Tables 3.2-3.7, Figs. 3.10, 3.12).

    Columns: table, source, target, n_gamma (gamma = 2 pi / (n_gamma d)), k (k~), td_angle_deg,
    cop_speed_max (xdot_cp(max)), d (per leg length), error_pct, note.
    """
    df = _csv("heeled_model_results.csv", dtype={"table": str})
    df["note"] = pd.Series([v if isinstance(v, str) else None for v in df["note"]],
                           index=df.index, dtype=object)
    df.attrs["provenance"] = {"file": "heeled_model_results.csv", **PROVENANCE["heeled_model_results.csv"]}
    return df

