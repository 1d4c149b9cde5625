"""``slipfit report DIR``: figures and report of a store, re-simulation, solution maps, bad input."""
from __future__ import annotations

import copy
import json
import math
import re
import shutil

import numpy as np
import pandas as pd
import pytest

from slipfit.cli import build_parser, main
from slipfit.fits.fitting.fit import fit
from slipfit.models.jsonio import write_json
from slipfit.fits.report.plots import plot_solution_map, plot_subject_grf
from slipfit.fits.cohort.store import StoreError, load_store, resimulate
from slipfit.fits.report import build_report, error_summary, model_curves
from slipfit.ocp.solution_map import solution_map
from slipfit.models.case import ApexState
from slipfit.models.params import ModelConfig, Params
from slipfit.models.simulate import simulate
from slipfit.ocp.cases import geyer_2006_case

from _fit_synth import synthetic_subject  # registered by conftest.py

TAN = {"model": {"cop": "tan", "symmetric": True, "legs": ["R", "L"]},
       "params": {"k": 20.0, "td_angle": 0.35, "d": 0.15, "n_gamma": 3.0}, "apex_speed": 0.35}
FAILING = {"id": "s_fail", "mass_kg": 70.0, "leg_length_m": 1.0, "legs": ["R", "L"],
           "targets": {"step_length": {"R": 0.6, "L": 0.6}, "single_support": {"R": 0.4, "L": 0.4}},
           "model": {"cop": "fixed", "symmetric": True}, "params": {"k": 1.0, "td_angle": 0.6}}
CSV_REASON = "all starts failed (no walking start)"


def _store_json(res, variant: str) -> dict:
    out = res.to_dict()
    out["subject"] = res.subject.to_dict()
    out["model_variant"] = variant
    return out


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A store with one solved (tan, synthetic heeled subject) and one failed fit."""
    d = tmp_path_factory.mktemp("store")
    (d / "fits").mkdir()
    subj, _ = synthetic_subject(TAN, sid="heel_1", noise=0.02, seed=3)
    ok = fit(dict(subj, model={"cop": "tan", "symmetric": True},
                  params={"k": 18.0, "td_angle": 0.33, "d": 0.15, "n_gamma": 3.0}),
             free=["k", "td_angle", "apex_speed"], starts=1, identifiability=False)
    assert ok.solved, ok.message
    bad = fit(copy.deepcopy(FAILING), free=["k"], starts=1, apex_speed=0.05,
              identifiability=False, start_box=1.0, fallback=False)
    assert not bad.solved and bad.status in {"infeasible", "not_converged", "failed_verification"}
    fits = {"heel_1__tan": _store_json(ok, "tan"), "s_fail__fixed": _store_json(bad, "fixed")}
    for name, obj in fits.items():
        write_json(str(d / "fits" / f"{name}.json"), obj)
    rows = [{"subject_id": "heel_1", "model": "tan", "status": "solved", "reason": ""},
            {"subject_id": "s_fail", "model": "fixed", "status": str(bad.status), "reason": CSV_REASON}]
    for row, obj in zip(rows, fits.values()):
        for name, per in (obj["errors_pct"] or {}).items():
            for leg, v in per.items():
                row[f"err.{name}.{leg}"] = v
    pd.DataFrame(rows).to_csv(d / "results.csv", index=False)
    (d / "config.json").write_text(json.dumps({"models": ["tan", "fixed"], "starts": 1}))
    return d, fits


def _links(md: str) -> set[str]:
    return set(re.findall(r"\]\((figures/[^)\s]+\.png)\)", md))


# ---------------------------------------------------------------------- the report
def test_report_writes_and_links_every_figure(store, tmp_path):
    d, fits = _copy(store, tmp_path)
    (d / "figures").mkdir()
    (d / "figures" / "grf_stale.png").write_bytes(b"old")   # a stale figure of an earlier run
    rep = build_report(d, map_grid=2, html=True)
    md = (d / "report.md").read_text()
    pngs = {f"figures/{p.name}" for p in (d / "figures").glob("*.png")}
    for name in ("grf_heel_1", "cop_heel_1", "errors_heel_1", "errors_heatmap", "solution_map"):
        assert f"figures/{name}.png" in pngs, name
    assert "figures/grf_s_fail.png" not in pngs and "figures/grf_stale.png" not in pngs
    assert _links(md) == pngs                       # every PNG that exists is linked, no dead link
    for p in pngs:
        assert (d / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (d / p).stat().st_size > 5000
    # every fit is listed with its status; the failed one with its reason (CSV) and message (JSON)
    status = fits["s_fail__fixed"]["status"]   # a SPEC status: the closest a start came
    assert re.search(r"\| s_fail \| fixed \| " + status + r" \| " + re.escape(CSV_REASON), md)
    assert fits["s_fail__fixed"]["message"] in md
    assert re.search(r"\| heel_1 \| tan \| solved \|", md)
    html = (d / "report.html").read_text()
    assert all(f'src="{p}"' in html for p in pngs)
    assert {p.relative_to(d).as_posix() for p in rep.figures} == pngs


def test_error_summary_matches_the_stored_errors(store):
    d, fits = store
    errs = [abs(v) for per in fits["heel_1__tan"]["errors_pct"].values() for v in per.values()]
    s = error_summary(load_store(d)).set_index("model")
    assert s.loc["tan", "median_pct"] == pytest.approx(np.median(errs), rel=1e-12)
    assert s.loc["tan", "share_below_10"] == pytest.approx(np.mean(np.array(errs) < 10))
    six = fits["heel_1__tan"]["err_sim"]["errors"]
    assert s.loc["tan", "errsim_median_pct"] == pytest.approx(np.median(six), rel=1e-12)
    assert s.loc["fixed", "solved"] == 0 and math.isnan(s.loc["fixed", "median_pct"])


def test_figure_curves_reproduce_the_stored_gait(store):
    """The GRF drawn is the fitted model: the re-simulation from the JSON's model, params and
    apex reproduces the JSON's stance times, events and peak force."""
    d, fits = store
    stored = fits["heel_1__tan"]
    f = next(x for x in load_store(d) if x.solved)
    gait = f.gait()
    curves = model_curves(gait)
    for leg in ("R", "L"):
        c = curves[leg]
        assert c["t"].iloc[-1] == pytest.approx(stored["outputs"]["stance_time"][leg], abs=1e-6)
        assert c["s"].iloc[0] == 0.0 and c["s"].iloc[-1] == 1.0
        assert abs(c["fy"].iloc[0]) < 1e-6 and abs(c["fy"].iloc[-1]) < 1e-6  # F = 0 at TD and LO
        assert c["fy"].max() == pytest.approx(stored["outputs"]["peak_fy"][leg], abs=1e-3)
    sim = [e for e in gait.events if e["t"] <= gait.stride_time() + 1e-9]
    assert [(e["leg"], e["kind"]) for e in sim] == [(e["leg"], e["kind"]) for e in stored["events"]]
    assert max(abs(a["t"] - b["t"]) for a, b in zip(sim, stored["events"])) < 1e-6
    # ... and so does an independent integrator (scipy DOP853, not the fit's own RK8 check)
    ref = resimulate(stored, "dop853")
    ref_ev = [e for e in ref.events if e["t"] <= ref.stride_time() + 1e-9]
    assert [(e["leg"], e["kind"]) for e in ref_ev] == [(e["leg"], e["kind"]) for e in sim]
    assert max(abs(a["t"] - b["t"]) for a, b in zip(ref_ev, sim)) < 1e-6
    # the figure draws these curves and names each model's R^2 from the fit
    subject = f.subject()
    fig = plot_subject_grf({"tan": curves}, ["R", "L"], subject.nondimensional_grf(),
                           {"tan": stored["r2"]})
    ax = fig.axes[0]
    model_line = next(l for l in ax.get_lines() if l.get_label().startswith("tan model"))
    assert np.allclose(model_line.get_ydata(), curves["R"]["fy"])
    assert f"$R^2$ = {stored['r2']['R']['fy']:.3f}" in model_line.get_label()
    assert any(l.get_label() == "data" for l in ax.get_lines())


def test_subjects_filter_no_map_and_thesis_values(store, tmp_path):
    d, _ = _copy(store, tmp_path)
    summary = {"variants": {"tan": {
        "thesis_law": "omega2", "thesis_tables": {"sim": "Table 4.6"},
        "errors": {"ours": {"median_pct": 1.0},
                   "thesis_sim_all": {"median_pct": 32.205, "share_below_10": 0.2}},
        "per_subject": [{"subject_id": "heel_1", "thesis_sim_sum_pct": 123.25}]}}}
    (d / "summary.json").write_text(json.dumps(summary))
    rep = build_report(d, solution_map=False, subjects=["heel_1"])
    md = rep.markdown.read_text()
    assert "s_fail" not in md and "Skipped (--no-map)" in md
    assert not (d / "figures" / "solution_map.png").exists()
    s = error_summary(rep.fits, summary).set_index("model")
    assert s.loc["tan", "thesis_median_pct"] == 32.205 and s.loc["tan", "thesis_share_below_10"] == 0.2
    assert re.search(r"\| tan \|.*\| 32\.2 \| 0\.2 \| Table 4\.6 \(omega2\) \|", md)
    assert re.search(r"\| heel_1 \| tan \| solved \|.*\| 123 \|", md)   # thesis Err_sim sum beside ours
    with pytest.raises(StoreError, match="nobody"):
        build_report(d, solution_map=False, subjects=["nobody"])


def _copy(store, tmp_path):
    d, fits = store
    dst = tmp_path / "store"
    shutil.copytree(d, dst)
    return dst, fits


# ---------------------------------------------------------------------- bad input, CLI
def test_missing_or_empty_dir_is_an_error_naming_it(tmp_path, capsys):
    missing = tmp_path / "no_such_store"
    assert main(["report", str(missing), "--no-map"]) == 2
    assert str(missing) in capsys.readouterr().err
    empty = tmp_path / "empty_store"
    (empty / "fits").mkdir(parents=True)
    assert main(["report", str(empty)]) == 2
    err = capsys.readouterr().err
    assert str(empty) in err and "no fits" in err
    with pytest.raises(StoreError, match=re.escape(str(missing))):
        build_report(missing)


def test_cli_registers_report():
    args = build_parser().parse_args(["report", "DIR", "--no-map", "--subjects", "a", "b",
                                      "--map-grid", "3"])
    assert args.dir == "DIR" and args.no_map and args.subjects == ["a", "b"] and args.map_grid == 3
    assert callable(args.func)


# ---------------------------------------------------------------------- solution map
def test_solution_map_geyer_marks_solvable_points_and_speeds_agree(tmp_path):
    """2 x 2 around the SPEC golden Geyer 2006 gait plus a column of far too soft legs (k~ = 2,
    no walking gait): solvable points are solved and their speed equals an independent
    (scipy DOP853) simulation of each point's own apex state and parameters."""
    k0, th0 = 14000 / (80 * 9.81), math.radians(21)
    df = solution_map(geyer_2006_case(), x=("k", [2.0, k0, 19.0]),
                      y=("td_angle", [th0, math.radians(22)]), output=["speed", "step_length"])
    assert len(df) == 6 and set(df.columns) >= {"k", "td_angle", "solved", "speed", "speed_si"}
    soft = df[df["k"] == 2.0]
    assert not soft["solved"].any() and soft["speed"].isna().all()
    good = df[df["k"] > 2.0]
    assert good["solved"].all(), good[["k", "td_angle", "status", "message"]]
    golden = good[(good["k"] == k0) & (good["td_angle"] == th0)].iloc[0]
    assert golden["speed_si"] == pytest.approx(1.157, abs=1e-3)       # SPEC section 8
    assert golden["apex_y"] == pytest.approx(0.970835, abs=1e-5)
    config = ModelConfig.from_dict(geyer_2006_case()["model"])
    for _, r in good.iterrows():
        params = Params.from_dict(r["params"], config.legs, symmetric=True)
        assert params.get("k", "R") == r["k"] and params.get("td_angle", "L") == r["td_angle"]
        apex = ApexState(r["apex_leg"], r["apex_dx"], r["apex_y"], r["apex_vx"],
                         r["apex_cop_progress"], r["apex_cop_speed"], r["apex_theta_td"])
        g = simulate(config, params, apex, 2, method="dop853")
        assert g.ok and g.periodicity_residual() < 1e-6
        assert g.outputs()["speed"] == pytest.approx(r["speed"], abs=1e-6)
    png = plot_solution_map(df, tmp_path / "map.png", title="Geyer 2006")
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_solution_map_rejects_quantities_the_model_does_not_read():
    with pytest.raises(ValueError, match="rho"):
        solution_map(geyer_2006_case(), x=("k", [17.0]), y=("rho", [0.2]))
    with pytest.raises(ValueError, match="symmetric"):
        solution_map(geyer_2006_case(), x=("k.R", [17.0]), y=("td_angle", [0.36]))
    with pytest.raises(ValueError, match="td_angle"):
        solution_map(geyer_2006_case(), x=("k", [17.0]), y=("td_angle", [2.0]))


def test_error_heatmap_reads_ten_percent_as_ten_percent():
    import matplotlib.pyplot as plt

    """Issue 12: the 10 % line sits on a labelled tick, cells just below it are green and just
    above it red, whatever the largest error (a 400 % cell must not stretch the scale)."""
    from slipfit.fits.fitting.metrics import GOOD_ERROR_PCT
    from slipfit.fits.report.plots import plot_error_heatmap

    t = pd.DataFrame([[0.5, 0.9 * GOOD_ERROR_PCT, 1.1 * GOOD_ERROR_PCT], [40.0, 400.0, np.nan]],
                     index=["a", "b"], columns=["x", "y", "z"])
    fig = plot_error_heatmap(t)
    ax, cb = fig.axes[0], fig.axes[1]
    labels = {float(l.get_text()): y for l, y in zip(cb.get_yticklabels(), cb.get_yticks())}
    assert GOOD_ERROR_PCT in labels
    (line,) = [l for l in cb.get_lines()]
    assert np.allclose(line.get_ydata(), labels[GOOD_ERROR_PCT])
    # the line divides the colour bar between the classes either side of it
    frac = cb.transAxes.inverted().transform(cb.transData.transform((0, labels[GOOD_ERROR_PCT])))[1]
    ticks = sorted(labels)
    assert frac == pytest.approx(ticks.index(GOOD_ERROR_PCT) / len(ticks), abs=0.02)
    rgba = ax.get_images()[0].to_rgba(ax.get_images()[0].get_array())
    below, above = rgba[0, 1], rgba[0, 2]
    assert below[1] > below[0] and above[0] > above[1]  # green below 10 %, red above
    plt.close(fig)


def test_grf_panels_say_model_only_without_measured_curves(store):
    """A panel draws the data or says it has none (the stroke cohort has no GRF)."""
    import matplotlib.pyplot as plt

    d, _ = store
    f = next(x for x in load_store(d) if x.solved)
    curves = model_curves(f.gait())
    fig = plot_subject_grf({"tan": curves}, ["R", "L"], {})
    titles = [a.get_title() for a in fig.axes]
    assert titles and all("model only" in t and "data" not in t.replace("measured", "") for t in titles)
    assert not any(l.get_label() == "data" for a in fig.axes for l in a.get_lines())
    fig = plot_subject_grf({"tan": curves}, ["R", "L"], f.subject().nondimensional_grf())
    assert all("model vs data" in a.get_title() for a in fig.axes)
    plt.close("all")


def test_estimation_section_states_dof_and_the_checks_outside(store, tmp_path):
    """Issue 12: the report says per fit how many unknowns it estimates from how many data, and
    which plausibility checks its gait fails; recomputed here from the stored records."""
    from slipfit.fits.report.estimation import estimation_rows
    from slipfit.fits.report.tables import dof_table

    d, fits = store
    stored = load_store(d)
    rows = estimation_rows(stored).set_index("fit")
    assert list(rows.index) == [f.label for f in stored if f.solved]
    doc = fits["heel_1__tan"]
    dof = doc["dof"]
    label = next(f.label for f in stored if f.solved)
    row, counts = rows.loc[label], dof_table(stored).set_index("fit").loc[label]
    assert counts["effective unknowns"] == len(dof["free"]) - len(dof["fixed_by_periodicity"])
    assert counts["independent data"] == dof["n_data"]
    assert bool(row["over-determined"]) == (dof["n_data"] > counts["effective unknowns"])
    from slipfit.fits.fitting.plausibility import MARGIN_TOLERANCE

    checks = doc["plausibility"]["checks"]
    # outside: beyond a bound by more than the checks' tolerance (a re-simulated value within
    # MARGIN_TOLERANCE of a bound the NLP imposed at its nodes counts as inside)
    def tol(c):
        return MARGIN_TOLERANCE * max(1.0, abs(c["value"]))
    outside = [c["name"] for c in checks
               if (c["lower"] is not None and c["value"] < c["lower"] - tol(c))
               or (c["upper"] is not None and c["value"] > c["upper"] + tol(c))]
    assert row["plausibility checks inside"] == f"{len(checks) - len(outside)}/{len(checks)}"
    assert all(name in row["outside"] for name in outside)
    if not outside:
        assert row["outside"] == "none"
    d2, _ = _copy(store, tmp_path)
    build_report(d2, solution_map=False)
    md = (d2 / "report.md").read_text()
    assert "## What the fits estimate" in md


def test_interval_section_reads_the_stored_intervals_and_counts_ratios(store, tmp_path):
    """Issue 14: the report's "How sure the estimates are" lists each solved fit's intervals as
    stored (or why it has none), and its headline counts the ratio intervals that exclude 1."""
    from slipfit.fits.report.intervals import interval_rows, ratio_headline

    d, fits = store
    stored = load_store(d)
    params, ratios = interval_rows(stored)
    u = fits["heel_1__tan"]["uncertainty"]
    row = params.set_index("fit").loc[next(f.label for f in stored if f.solved)]
    if u.get("available"):
        for lab, rec in u["params"].items():
            lo, hi = (float(x) for x in re.findall(r"\[(\S+), (\S+)\]", row[lab])[0])
            assert lo == pytest.approx(rec["lower"], rel=1e-3) and hi == pytest.approx(rec["upper"], rel=1e-3)
    else:
        assert row["intervals"] == u["reason"]
    assert ratios.empty  # a symmetric fit has no per-leg ratio
    table = pd.DataFrame([{"ratio": "k.MP/k.LP", "lower": lo, "upper": hi}
                          for lo, hi in ((1.1, 1.5), (0.5, 0.9), (0.9, 1.2), (0.95, 1.01))])
    assert ratio_headline(table).startswith("k.MP/k.LP: the interval excludes 1 in 2 of 4 fits "
                                            "(1 above 1, 1 below)")
    d2, _ = _copy(store, tmp_path)
    build_report(d2, solution_map=False)
    md = (d2 / "report.md").read_text()
    assert "## How sure the estimates are" in md
    summary = json.loads((d2 / "report_summary.json").read_text())
    assert summary["ratio_intervals"] == []
