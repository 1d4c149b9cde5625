"""Row-parallel solution map (slipfit.ocp.map_rows via solution_map(workers=...)) and
``slipfit map``: map points against independent single cold solves and re-simulations."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from slipfit.commands.solution_map import parse_over
from slipfit.models.case import ApexState, parse_case
from slipfit.models.simulate import apex_energy_vx, simulate
from slipfit.ocp.cases import geyer_2006_case
from slipfit.ocp.solution_map import solution_map
from slipfit.ocp.solve import GaitProblem

KS = np.linspace(10.0, 60.0, 6)
THS = np.radians(np.linspace(15.0, 25.0, 5))


@pytest.fixture(scope="module")
def rows_map():
    return solution_map(geyer_2006_case(), x=("k", KS), y=("td_angle", THS), workers=2,
                        stability=True)


def _point_case(k: float, th: float) -> dict:
    case = geyer_2006_case()
    case["params"] = {"k": float(k), "td_angle": float(th)}
    return case


def test_row_map_has_every_grid_point_and_some_periodic_gaits(rows_map):
    assert len(rows_map) == KS.size * THS.size
    assert sorted(zip(rows_map.i, rows_map.j)) == [(i, j) for i in range(6) for j in range(5)]
    assert rows_map["solved"].sum() >= 5
    assert {"speed", "max_abs_eig", "stable", "apex_y", "gait_value"} <= set(rows_map.columns)


def test_row_map_points_agree_with_independent_cold_solves(rows_map):
    rng = np.random.default_rng(3)
    ok = rows_map[rows_map.solved]
    sample = list(ok.index[rng.permutation(len(ok))[:4]])
    sample += list(rows_map[~rows_map.solved].index[:2])
    other_branch: list = []
    same_branch = 0
    for idx in sample:
        r = rows_map.loc[idx]
        res = GaitProblem(_point_case(r.k, r.td_angle)).solve()
        if r.solved:
            assert res.solved, (r.k, r.td_angle, res.message)
            if abs(res.apex.y - r.apex_y) > 1e-3:
                # fixed energy, fixed (k, td_angle): SLIP walking has more than one fixed point
                # (e.g. apex y 0.925 and 0.994 at k = 10, 22.5 deg); the cold solve's scan took
                # another branch than the continuation.  The map's must then be a periodic gait
                # itself (re-simulated independently in the next test); count it.
                other_branch.append((r.k, r.td_angle))
                continue
            for f in ("dx", "y", "vx"):
                assert abs(getattr(res.apex, f) - r[f"apex_{f}"]) < 1e-6, (r.k, r.td_angle, f)
            assert abs(res.gait.outputs()["speed"] - r.speed) < 1e-6
            same_branch += 1
        elif res.solved:  # a gait the map missed would be a different statement: check it
            pytest.fail(f"k={r.k}, td_angle={r.td_angle}: map says {r.status}, a cold solve "
                        f"finds a periodic gait")
    assert same_branch >= len(other_branch), other_branch


def test_row_map_periodic_points_resimulate_periodic_and_their_stability_shows(rows_map):
    c = parse_case(geyer_2006_case())
    for _, r in rows_map[rows_map.solved].iterrows():
        pc = parse_case(_point_case(r.k, r.td_angle))
        apex = ApexState.from_dict({f: r[f"apex_{f}"] for f in ("leg", "dx", "y", "vx")},
                                   c.config.legs)
        gait = simulate(pc.config, pc.params, apex, 2)
        assert gait.ok and gait.periodicity_residual() < 1e-6
        assert r.stable == bool(r.max_abs_eig < 1)
        # the stability by its behaviour, not by the same eigenvalue code: an apex 1e-5 higher
        # at the same energy, walked 25 steps, returns (stable) or drifts away / falls (unstable)
        y1 = apex.y + 1e-5
        pert = ApexState(apex.leg, apex.dx, y1,
                         apex_energy_vx(pc.config, pc.params, apex.leg, apex.dx, y1, r.gait_value))
        walk = simulate(pc.config, pc.params, pert, 25)
        dev = (max(abs(walk.apexes[-1].dx - apex.dx), abs(walk.apexes[-1].y - apex.y))
               if walk.ok else math.inf)
        if r.max_abs_eig < 0.8:
            assert dev < 1e-5, (r.k, r.td_angle, r.max_abs_eig, dev)
        elif r.max_abs_eig > 1.3:
            assert dev > 1e-5, (r.k, r.td_angle, r.max_abs_eig, dev)


def test_serial_and_row_maps_agree_where_both_solved(rows_map):
    serial = solution_map(geyer_2006_case(), x=("k", KS[:3]), y=("td_angle", THS[:2]))
    both = serial.merge(rows_map, on=["i", "j"], suffixes=("_s", "_r"))
    both = both[both.solved_s & both.solved_r]
    # the two marches may follow different fixed points of the same parameters (fixed energy:
    # more than one periodic gait, e.g. speed 0.307 and 0.352 at k = 20, 15 deg); on the same
    # branch (same apex height) they must agree
    same = both[(both.apex_y_s - both.apex_y_r).abs() < 1e-3]
    assert len(same) >= 1
    assert np.allclose(same.speed_s, same.speed_r, atol=1e-6)
    assert np.allclose(same.apex_vx_s, same.apex_vx_r, atol=1e-6)


def test_parse_over_units():
    name, v, note = parse_over("td_angle_deg=15:25:3")
    assert name == "td_angle" and np.allclose(v, np.radians([15, 20, 25])) and note is None
    name, v, note = parse_over("td_angle=15:25:3")
    assert np.allclose(v, np.radians([15, 20, 25])) and "degrees" in note
    name, v, note = parse_over("td_angle=0.3:0.4:2")
    assert np.allclose(v, [0.3, 0.4]) and note is None
    for bad in ("td_angle=1:25:3", "k_deg=1:2:3", "k=1:2:1", "k=2:1:3", "k=1:2", "k=a:2:3",
                "k=1:2:2.5"):
        with pytest.raises(ValueError):
            parse_over(bad)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slipfit.cli", *args], capture_output=True,
                          text=True, timeout=600)


@pytest.mark.parametrize("over", [["kk=10:60:3", "td_angle_deg=15:25:3"],
                                  ["k=60:10:3", "td_angle_deg=15:25:3"],
                                  ["k=10:60:1", "td_angle_deg=15:25:3"],
                                  ["k=10:60:3", "td_angle=1:25:3"],
                                  ["k=10:60:3"]])
def test_cli_map_bad_over_is_one_line_exit_2(tmp_path, over):
    p = _cli("map", "builtin:geyer_2006", "--over", *over, "--out", str(tmp_path / "m"))
    assert p.returncode == 2, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "error" in p.stderr
    assert not (tmp_path / "m" / "map.csv").exists()


def test_cli_map_unwritable_out_is_exit_2_before_solving(tmp_path):
    (tmp_path / "f").write_text("x")
    p = _cli("map", "builtin:geyer_2006", "--over", "k=10:60:3", "td_angle_deg=15:25:3",
             "--out", str(tmp_path / "f"))
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


def test_cli_map_writes_table_json_and_figure(tmp_path):
    out = tmp_path / "MAP"
    p = _cli("map", "builtin:geyer_2006", "--over", "k=15:25:3", "td_angle=19:22:2",
             "--workers", "2", "--out", str(out), "--no-progress")
    assert p.returncode == 0, p.stderr
    assert "read as degrees" in p.stderr
    for f in ("map.csv", "map.json", "map.png"):
        assert (out / f).stat().st_size > 0
    doc = json.loads((out / "map.json").read_text())
    pts = doc["points"]
    assert len(pts) == 6 and doc["x"] == "k" and doc["y"] == "td_angle"
    assert "read as degrees" in doc["notes"][0]
    assert all(math.isclose(q["td_angle_deg"], math.degrees(q["td_angle"])) for q in pts)
    assert any(q["solved"] for q in pts)


def test_row_map_does_not_depend_on_the_number_of_workers(rows_map):
    # results are taken in submission order and re-seeds planned from them: one process (tasks
    # run in order) and two (tasks finish in any order) give the same map
    one = solution_map(geyer_2006_case(), x=("k", KS), y=("td_angle", THS), workers=1,
                       stability=True)
    assert (one.solved == rows_map.solved).all()
    assert list(one.status) == list(rows_map.status)
    s = one.solved
    assert np.allclose(one.apex_y[s], rows_map.apex_y[s], rtol=0, atol=1e-12)
    assert np.allclose(one.max_abs_eig[s], rows_map.max_abs_eig[s], rtol=0, atol=1e-12)
    assert one.attrs["reseeded"] == rows_map.attrs["reseeded"]
