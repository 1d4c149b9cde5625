"""Built-in thesis data sets against the source CSVs, read independently here."""
import csv
import filecmp
from importlib import resources
from pathlib import Path

import pytest

from slipfit.fits.subjects import datasets as D
from slipfit.fits.subjects.subject import Subject

PKG = resources.files("slipfit.fits.subjects.data")


def _rows(name):
    with PKG.joinpath(name).open() as fh:
        return list(csv.DictReader(fh))


PACKAGED = ("stroke_demographics.csv", "stroke_gait.csv", "errors_omega1_cum.csv",
            "errors_omega1_sim.csv", "errors_omega2_cum.csv", "errors_omega2_sim.csv",
            "heeled_literature.csv", "heeled_model_results.csv", "README.md")


def test_package_data_files_present():
    names = D.data_files()
    for name in PACKAGED:
        assert name in names
    assert "inconsistencies" in D.data_readme()


def test_package_data_files_verbatim_copies_of_the_shared_tables(thesis_data_dir, need_file):
    for name in PACKAGED:
        if name.endswith(".csv"):
            src = need_file(thesis_data_dir / name)
            assert filecmp.cmp(src, Path(str(PKG.joinpath(name))), shallow=False), name


def test_stroke_cohort_targets_equal_source():
    cohort = D.stroke_cohort()
    assert len(cohort) == 15
    demo = {r["subject"]: r for r in _rows("stroke_demographics.csv")}
    gait = {r["subject"]: r for r in _rows("stroke_gait.csv")}
    assert len({s.id for s in cohort}) == 15
    for s in cohort:
        n = str(s.provenance["thesis_subject"])
        g, d = gait[n], demo[n]
        f = lambda k: float(g[k])
        assert s.legs == ("MP", "LP")
        assert s.mass_kg == float(d["mass_kg"])
        assert s.leg_length_m == f("leg_length_m")
        assert s.speed_mps == f("speed_mps")
        assert s.targets == {
            "single_support": {"MP": f("single_stance_s_MP"), "LP": f("single_stance_s_LP")},
            "double_support": {"MP": f("double_stance_s_LP_MP"), "LP": f("double_stance_s_MP_LP")},
            "step_length": {"MP": f("step_length_m_LP_MP"), "LP": f("step_length_m_MP_LP")},
            "cadence": {"MP": f("cadence_spm_MP"), "LP": f("cadence_spm_LP")},
            "theta_td": {"MP": f("td_angle_rad_MP"), "LP": f("td_angle_rad_LP")},  # data (issue 12)
        }
        assert s.params == {"td_angle": {"MP": f("td_angle_rad_MP"), "LP": f("td_angle_rad_LP")}}
        assert s.provenance["apex_speed_mps_table_4_1"] == float(d["apex_speed_mps"])
        assert s.provenance["leg_length_m_table_4_1"] == float(d["leg_length_m"])
        assert "Table 4.1" in s.provenance["source"] and "Table 4.2" in s.provenance["source"]
        # serialisable and round-trips
        assert Subject.from_dict(s.to_dict()) == s
        assert Subject.from_row(s.to_row()) == s


def test_cadence_is_keyed_by_leading_leg_in_the_source():
    # 60 / cadence_MP = step time of the MP-leading step = DS(LP leading) + SS(LP)
    ok = 0
    for g in _rows("stroke_gait.csv"):
        f = lambda k: float(g[k])
        t_mp = f("double_stance_s_MP_LP") + f("single_stance_s_LP")
        t_lp = f("double_stance_s_LP_MP") + f("single_stance_s_MP")
        ok += abs(60 / t_mp / f("cadence_spm_MP") - 1) < 0.01 and abs(60 / t_lp / f("cadence_spm_LP") - 1) < 0.01
    assert ok >= 13


def test_inconsistency_flags_match_the_data_readme():
    cohort = {s.provenance["thesis_subject"]: s for s in D.stroke_cohort()}
    flags = {n: set(s.provenance["flags"]) for n, s in cohort.items()}
    consistent = {n for n, f in flags.items() if "speed_inconsistent_with_steps" not in f}
    assert consistent == {1, 4, 5, 6, 14}            # README: within 5 % only for these
    assert {n for n, f in flags.items() if "apex_speed_t41_vs_speed_t42_suspect_swap" in f} == {12, 13}
    assert {n for n, f in flags.items() if "very_small_td_angle" in f} == {8, 13, 14}
    assert {n for n, f in flags.items() if "step_exceeds_2l0_sin45" in f} == {12}
    n_steps = sum(len(s.provenance["checks"]["steps_exceeding_fixed_pivot_reach"]) for s in cohort.values())
    assert n_steps == 22                              # README: 22 of the 30 steps
    assert {n for n, f in flags.items() if "leg_length_differs_t41_t42" in f} == {1, 7, 13}
    assert cohort[9].provenance["checks"]["implied_speed_mps"] == pytest.approx(0.16, abs=0.005)
    assert cohort[12].provenance["checks"]["implied_speed_mps"] == pytest.approx(1.78, abs=0.005)


def test_stroke_table_merge():
    t = D.stroke_table()
    assert len(t) == 15
    gait = {int(r["subject"]): r for r in _rows("stroke_gait.csv")}
    demo = {int(r["subject"]): r for r in _rows("stroke_demographics.csv")}
    for _, r in t.iterrows():
        assert r.leg_length_m == float(gait[r.subject]["leg_length_m"])
        assert r.leg_length_m_t41 == float(demo[r.subject]["leg_length_m"])
        assert r.apex_speed_mps == float(demo[r.subject]["apex_speed_mps"])


@pytest.mark.parametrize("law", ["omega1", "omega2"])
@pytest.mark.parametrize("kind", ["cum", "sim"])
def test_thesis_errors_equal_csv(law, kind):
    df = D.thesis_errors(law, kind)
    rows = _rows(f"errors_{law}_{kind}.csv")
    assert list(df.columns) == list(rows[0].keys())
    assert len(df) == 15
    for (_, r), raw in zip(df.iterrows(), rows):
        for c, v in raw.items():
            assert r[c] == pytest.approx(float(v))
    tables = D.thesis_error_tables(law, kind)
    assert tables["stroke_01"]["step_length"]["MP"] == float(rows[0]["sl_LP_MP"])
    assert tables["stroke_01"]["double_support"]["LP"] == float(rows[0]["ds_MP_LP"])


def test_thesis_errors_bad_arguments():
    with pytest.raises(ValueError, match="law"):
        D.thesis_errors("omega3")
    with pytest.raises(ValueError, match="kind"):
        D.thesis_errors("omega2", "best")


def test_heeled_literature_and_results_equal_csv():
    lit = D.heeled_literature()
    raw = _rows("heeled_literature.csv")
    assert len(lit) == len(raw)
    for (_, r), x in zip(lit.iterrows(), raw):
        assert (r.source, r.condition, r.quantity, r.unit) == (x["source"], x["condition"], x["quantity"], x["unit"])
        assert r.thesis_line == int(x["thesis_line"])
        try:
            assert r.value == float(x["value"])
        except ValueError:
            assert r.value == x["value"]
    res = D.thesis_heeled_results()
    raw = _rows("heeled_model_results.csv")
    assert len(res) == len(raw)
    assert list(res["k"]) == [float(x["k"]) for x in raw]
    assert list(res["table"]) == [x["table"] for x in raw]


def test_literature_subjects():
    raw = [r for r in _rows("heeled_literature.csv") if r["source"] == "Chien"]
    val = {r["quantity"]: r["value"] for r in raw}
    s = D.literature_subject("Chien", "heeled")
    assert s.mass_kg == float(val["mass"]) and s.leg_length_m == float(val["leg_length"])
    assert s.speed_mps == 1.0
    assert s.targets["double_support_pct"] == {"R": float(val["double_support_pct"]), "L": float(val["double_support_pct"])}
    assert s.targets["single_support_pct"]["L"] == float(val["single_support_pct"])
    assert s.targets["stride_length"] == float(val["stride_length"])
    assert s.targets["cadence"]["R"] == float(val["cadence"])
    assert "nominal" not in s.provenance and s.provenance["thesis_lines"]["mass"] == 2124

    sh = D.literature_subject("Shang")
    assert sh.targets == {"single_support_pct": {"R": 34.0, "L": 34.0}, "double_support_pct": {"R": 17.0, "L": 17.0}}
    assert sh.provenance["nominal"] == {"mass_kg": 60.0, "leg_length_m": 1.0}
    assert any(o["quantity"] == "cop_gait_line" for o in sh.provenance["other_values"])

    es = D.literature_subject("Esenyel")
    assert es.targets == {"cadence": {"R": 112.0, "L": 112.0}} and es.speed_mps is None

    with pytest.raises(ValueError, match="speed"):
        D.literature_subject("Jung")
    j = D.literature_subject("Jung", "barefoot", speed_mps=1.3)
    assert j.mass_kg == 80.0 and j.leg_length_m == 1.0 and j.speed_mps == 1.3
    assert j.targets == {"cop_displacement": {"R": 0.15, "L": 0.15}}
    with pytest.raises(ValueError):
        D.literature_subject("Jung", speed_mps=2.0)
    with pytest.raises(ValueError, match="source"):
        D.literature_subject("Nobody")
    for src, cond in D.literature_sources():
        if src != "Jung":
            assert Subject.from_dict(D.literature_subject(src, cond).to_dict()).id
