"""The notebooks in notebooks/ run top to bottom (reduced settings, SLIPFIT_NB_FAST=1), write the
figures they claim, and their physics holds: every fitted gait re-simulates periodically, the
symmetric tan law's COP displacement is its d, and the hypothesis trend is a computed number."""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
#: Wall-time limit of one cell (s): the FAST runs take well under a minute each on 2 cores.
CELL_TIMEOUT_S = 600
PERIODIC_TOL = 1e-6


def run_notebook(name: str, tmp_path: Path, monkeypatch) -> tuple[dict, float]:
    """Execute notebooks/<name> in tmp_path with SLIPFIT_NB_FAST=1; returns (notebook, wall s)."""
    out = tmp_path / "out"
    out.mkdir()
    monkeypatch.setenv("SLIPFIT_NB_FAST", "1")
    monkeypatch.setenv("SLIPFIT_NB_OUT", str(out))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    t0 = time.perf_counter()
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:  # the failing cell and its traceback
        pytest.fail(f"{name} failed:\n{exc}")
    wall = time.perf_counter() - t0
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors, f"{name}: error outputs {[(e['ename'], e['evalue']) for e in errors]}"
    return nb, wall


def _nonempty_png(path: str | Path) -> None:
    p = Path(path)
    assert p.is_file(), f"figure {p} was claimed but not written"
    assert p.stat().st_size > 1000, f"figure {p} is (nearly) empty"
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{p} is not a PNG"


def test_notebooks_are_committed_without_outputs():
    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        for c in nb.cells:
            if c.cell_type == "code":
                assert not c.get("outputs") and c.get("execution_count") is None, \
                    f"{path.name}: a code cell has outputs or an execution count"


@pytest.mark.slow
def test_heeled_vs_barefoot_notebook(tmp_path, monkeypatch, optional_shared_dir):
    if optional_shared_dir is not None:  # the notebook's real barefoot trials
        monkeypatch.setenv("SLIPFIT_REAL_DATA", str(optional_shared_dir / "data" / "real"))
    nb, wall = run_notebook("heeled_vs_barefoot.ipynb", tmp_path, monkeypatch)
    out = tmp_path / "out"
    res = json.loads((out / "heeled_results.json").read_text())
    assert res["fast"] is True
    assert len(res["figures"]) >= 2
    for fig in res["figures"]:
        _nonempty_png(fig)
    solved = [f for f in res["fits"] if f["status"] == "solved"]
    assert len(solved) == len(res["fits"]) >= 2, [(f["condition"], f.get("message")) for f in res["fits"]]
    assert any(f["heel_cm"] == 0 for f in solved) and any(f["heel_cm"] > 0 for f in solved)
    for f in solved:
        # the fit's verifying re-simulation (event-driven simulator) returned to the same apex
        assert f["periodicity_residual"] < PERIODIC_TOL, f
        # a symmetric tan-law stance moves its COP by exactly d (SPEC section 4)
        assert f["cop_displacement_l0"] == pytest.approx(f["d_l0"], abs=1e-5), f
        # the table reports gamma by its SPEC definition (a consistency check of the table, not
        # physics), and the fitted values lie inside the law's bounds
        assert f["gamma_per_l0"] == pytest.approx(2 * math.pi / (f["n_gamma"] * f["d_l0"]), rel=1e-9)
        assert 0 < f["d_l0"] <= 0.35 and 0 < f["theta_td_deg"] < 90 and f["k~"] > 0
    # the hypothesis' trends are computed numbers, and the verdict one of the computed outcomes
    for q in ("S_TD_l0_per_rad", "k~", "theta_td_deg"):
        t = res["trend"][q]
        assert t["slope_per_cm_all"] is not None and math.isfinite(t["slope_per_cm_all"]), t
        assert t["predicted_sign"] in (-1, 1)
    assert res["overall"] in ("supported", "partly supported", "contradicted", "not testable")
    assert res["n_gamma_free"], "the identifiability cell with n_gamma free did not run"
    print(f"heeled_vs_barefoot.ipynb (FAST): {wall:.0f} s")


@pytest.mark.slow
def test_stroke_cohort_notebook(tmp_path, monkeypatch):
    nb, wall = run_notebook("stroke_cohort.ipynb", tmp_path, monkeypatch)
    out = tmp_path / "out"
    res = json.loads((out / "stroke_results.json").read_text())
    assert res["fast"] is True and len(res["subjects"]) == 3
    assert res["report_figures"], "the report wrote no figure"
    for fig in res["figures"] + res["report_figures"]:
        _nonempty_png(fig)
    # the thesis baseline recomputed from Table 4.6
    assert res["thesis_recomputed"]["median_pct"] == pytest.approx(32.2, abs=0.05)
    assert res["thesis_recomputed"]["share_below_10"] == pytest.approx(0.20, abs=0.005)
    assert res["statuses"].get("solved", 0) >= 2, res["statuses"]
    ours = res["errors"]["ours"]
    assert ours["n_subjects"] == res["statuses"]["solved"]
    assert math.isfinite(ours["median_pct"]) and 0 <= ours["share_below_10"] <= 1
    # every solved fit, re-simulated from its stored parameters and apex alone, is periodic and
    # reproduces the stored step lengths and support times
    assert len(res["resimulation"]) == res["statuses"]["solved"]
    for sid, r in res["resimulation"].items():
        assert r["ok"], sid
        assert r["periodicity_residual"] < PERIODIC_TOL, (sid, r)
        assert r["max_rel_diff_outputs"] < 1e-4, (sid, r)
    for row in res["k"]:
        if row["k~ MP"] is not None:
            assert row["k~ MP"] > 0 and row["k~ LP"] > 0
    # every solved fit's MP/LP stiffness ratio has its interval (residual-estimated noise: the
    # fits are over-determined), around the ratio of the two stored stiffnesses
    with_iv = [r for r in res["k"] if r.get("MP/LP lower") is not None]
    assert len(with_iv) == res["statuses"]["solved"]
    for r in with_iv:
        assert r["MP/LP lower"] < r["k~ MP"] / r["k~ LP"] < r["MP/LP upper"], r
        assert r["interval excludes 1"] == (r["MP/LP lower"] > 1 or r["MP/LP upper"] < 1), r
    assert res["k_ratio_intervals"]["n_excluding_1"] == sum(r["interval excludes 1"] for r in with_iv)
    print(f"stroke_cohort.ipynb (FAST): {wall:.0f} s")


@pytest.mark.slow
def test_speed_prediction_notebook(tmp_path, monkeypatch, shared_dir):
    """notebooks/speed_prediction.ipynb (FAST: one Schreiber participant): the comfortable trial
    fitted, the fast one predicted at its measured walking speed; the predicted gait, re-simulated
    from its apex alone, is periodic and walks that speed; every interval holds its prediction;
    the errors and the baseline's are recomputed here from the table's own values."""
    monkeypatch.setenv("SLIPFIT_SHARED", str(shared_dir))
    nb, wall = run_notebook("speed_prediction.ipynb", tmp_path, monkeypatch)
    res = json.loads((tmp_path / "out" / "speed_results.json").read_text())
    assert res["fast"] is True and len(res["participants"]) == 1
    for fig in res["figures"]:
        _nonempty_png(fig)
    sid = res["participants"][0]
    v5 = res["speeds"][sid]["c5"]
    assert res["speeds"][sid]["c4"] < v5
    p = res["predictions"][sid]
    if p["status"] == "solved":
        assert p["speed_mps"] == pytest.approx(v5, rel=1e-4)
        r = res["resimulation"][sid]
        assert r["ok"] and r["periodicity_residual"] < PERIODIC_TOL
        assert r["speed_mps"] == pytest.approx(v5, rel=1e-4)
        assert p["has_intervals"]
    rows = res["rows"]
    assert rows
    for row in rows:
        if row["predicted"] is not None:
            assert row["error %"] == pytest.approx(100 * (row["predicted"] / row["measured C5"] - 1))
            lo, hi = row["interval"]
            assert lo <= row["predicted"] <= hi, row
        if row["baseline (C4)"] is not None:
            assert row["baseline error %"] == pytest.approx(100 * (row["baseline (C4)"] / row["measured C5"] - 1))
    print(f"speed_prediction.ipynb (FAST): {wall:.0f} s")
