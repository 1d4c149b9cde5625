"""The lab trials people actually have (issue #13): two plates with one contact each, markers,
C3D, whole lab folders.  Every figure is compared with an INDEPENDENT computation from the same
files (tests/_lab_facts.py: own parsers, own contact detection, no slipfit code).

C3D vs .mot (Schreiber & Moissenet 2019 as converted by aaronsfox/zmp-opensim): the .mot is the
C3D's force-platform data (ezc3d convention: moments moved to the plate surface, COP = (-My/Fz,
Mx/Fz), rotated by the plate axes from CORNERS and shifted by their mean) LINEARLY interpolated
from the 1500 Hz analog grid (t = i/1500 s from the first analog frame) onto t = i/1000 s, and
rotated from the lab axes into X forward, Y up, Z = X x Y: X = -x, Y = z, Z = y for the trials
walking along the lab's -x and X = x, Y = z, Z = -y for those walking along +x; no translation,
markers (mm -> m) the same.  Our C3D reader infers that rotation (up = minus the plates' z axis,
forward = the pelvis markers' travel), so the tests compare its 1500 Hz output, interpolated
linearly onto the .mot's times, with the .mot itself.
"""
from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import _lab_facts as lf  # registered by conftest.py
from slipfit.fits.ingest import IngestWarning
from slipfit.fits.ingest.errors import IngestError
from slipfit.fits.ingest.pipeline import ingest
from slipfit.fits.subjects.subject import Subject

TRIALS = ["2014001_C4_05", "2014001_C5_01", "2014004_C4_02", "2014004_C5_01", "2014007_C4_04",
          "2014007_C5_04"]


@pytest.fixture
def lab(shared_dir):
    d = shared_dir / "data" / "real" / "schreiber_moissenet2019_dev"
    if not d.is_dir():
        pytest.skip(f"lab data not found: {d}")
    return d


@pytest.fixture
def c3d_walks(shared_dir):
    d = shared_dir / "data" / "real" / "opensim_core_c3d_overground"
    if not d.is_dir():
        pytest.skip(f"C3D data not found: {d}")
    return d


def _trial(lab: Path, name: str):
    for t in lf.schreiber_trials(lab):
        if t[0] == name:
            return t
    raise AssertionError(f"trial {name} not found")


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IngestWarning)
        return fn(*a, **k)


# ---------------------------------------------------------------------- the independent facts
def test_independent_facts_reproduce_readme(lab):
    """_lab_facts against the README's facts table: stance, double support, step length and peak
    force to the README's digits; the README's speeds are 1.4-2.8 % below the mean pelvis-marker
    velocity it defines (not reproducible from the files by any variant we tried)."""
    mass = lf.masses(lab)
    for name, mot, xml, trc, _ in lf.schreiber_trials(lab):
        f = lf.trial_facts(mot, xml, trc, mass[name.split("_")[0]])
        first, speed, st_l, st_r, ds, step, pk_l, pk_r = lf.README_FACTS[name]
        assert f.first_foot == first
        assert f.stance["L"] == pytest.approx(st_l, abs=2e-3)
        assert f.stance["R"] == pytest.approx(st_r, abs=2e-3)
        assert f.double_support == pytest.approx(ds, abs=2e-3)
        assert f.step_length == pytest.approx(step, abs=2e-3)
        assert f.peak_fy_bw["L"] == pytest.approx(pk_l, abs=0.01)
        assert f.peak_fy_bw["R"] == pytest.approx(pk_r, abs=0.01)
        assert 0.0 < f.speed / speed - 1 < 0.03


# ---------------------------------------------------------------------- six trials, two plates
@pytest.mark.parametrize("name", TRIALS)
@pytest.mark.parametrize("kind", ["mot", "c3d"])
def test_two_plate_trial_matches_independent(lab, name, kind):
    """Stance per foot, double support and step length of the plate step (keyed by its leading
    foot), walking speed: within 2 % of the independent computation, from the .mot + .xml + .trc
    and from the .c3d alone (its own markers, the plate-to-foot assignment from the foot
    markers).  The subject is what Subject takes as it is."""
    _, mot, xml, trc, c3d = _trial(lab, name)
    mass = lf.masses(lab)[name.split("_")[0]]
    f = lf.trial_facts(mot, xml, trc, mass)
    files = [mot, xml, trc] if kind == "mot" else [c3d]
    s = _quiet(ingest, files, mass)
    subj = Subject.from_dict(s)  # the ingest result is a valid SUBJECT as it is
    # a real trial's pelvis speed agrees with its own stride (within 3 %: speed = stride length /
    # stride time holds for one walk up to the speed changes within it)
    assert "stride_speed_unusual" not in [w["code"] for w in subj.warnings]
    T, P = s["targets"], s["provenance"]
    # the leg at lift-off (COM to COP) is not shorter than at touchdown (l0, eq. 4.1): the push-off
    # lengthens it, by less than a tenth
    lo = P["leg_length"]["lift_off_per_leg_m"]
    assert lo and all(1.0 <= v / s["leg_length_m"] < 1.1 for v in lo.values())
    for foot in ("R", "L"):
        assert T["stance_time"][foot] == pytest.approx(f.stance[foot], rel=0.02)
    lead = f.leading
    assert T["double_support"] == {lead: pytest.approx(f.double_support, rel=0.02)}
    assert T["step_length"][lead] == pytest.approx(f.step_length, rel=0.02)
    assert T["step_time"][lead] == pytest.approx(f.step_time, rel=0.02)
    assert T["speed"] == pytest.approx(f.speed, rel=0.02)
    assert s["speed_mps"] == T["speed"]
    assert T["peak_fy"][lead] / (mass * 9.81) == pytest.approx(f.peak_fy_bw[lead], rel=0.02)
    assert P["sources"]["double_support"] == {lead: "plates"}
    assert P["sources"]["step_length"][lead] == "plates"
    assert P["sources"]["speed"].startswith("mean pelvis-marker velocity")
    # the other foot's double support needs an off-plate event: missing, with the reason
    other = "R" if lead == "L" else "L"
    assert "kinematic" in P["missing"][f"double_support.{other}"]
    # the second step (off-plate touchdown from the markers) fills the other foot's step
    assert P["sources"]["step_length"][other] == "plates+markers"
    assert "Zeni" in P["kinematic_events"][0]["method"]
    assert "step_frequency" in T and "cadence" not in T
    if kind == "c3d":
        cont = P["plate_contacts"][0]
        assert sorted(c["foot"] for c in cont) == ["L", "R"]
        assert all(c["status"] == "whole" and c["assigned_by"] == "nearest foot markers" for c in cont)


@pytest.mark.parametrize("name", TRIALS)
def test_c3d_same_contacts_forces_cop_as_mot(lab, name):
    """The .c3d read by slipfit (1500 Hz, its own frame inference and plate-to-foot assignment)
    against the .mot read by the independent parser: contacts within 1 ms, forces within 1 % of
    body weight, COP within 2 mm (where Fy > 50 N: the .mot's first loaded samples are
    interpolated with the unloaded zeros)."""
    from slipfit.fits.ingest.trial import TrialFiles, read_trial_forces
    from slipfit.fits.ingest.io import foot_arrays
    _, mot, xml, trc, c3d = _trial(lab, name)
    mass = lf.masses(lab)[name.split("_")[0]]
    bw = mass * lf.G
    table, _ = _quiet(read_trial_forces, c3d, TrialFiles.sort([c3d]))
    assert table.attrs["c3d"]["analog_rate_hz"] == 1500.0
    t, F = foot_arrays(table)
    cols = lf.read_mot(mot)
    tm = cols["time"]
    for foot, pre in lf.read_feet(xml).items():
        c_mot = lf.contacts(tm, cols[pre + "vy"])
        c_c3d = lf.contacts(t, F[foot]["fy"])
        assert len(c_mot) == len(c_c3d) == 1
        assert np.max(np.abs(np.subtract(c_mot, c_c3d))) < 1e-3
        for ours, theirs in (("fx", "vx"), ("fy", "vy"), ("fz", "vz")):
            assert np.max(np.abs(np.interp(tm, t, F[foot][ours]) - cols[pre + theirs])) < 0.01 * bw
        loaded = cols[pre + "vy"] > 50.0
        for ours, theirs in (("cop_x", "px"), ("cop_z", "pz")):
            got = np.interp(tm, t, np.nan_to_num(F[foot][ours]))[loaded]
            assert np.max(np.abs(got - cols[pre + theirs][loaded])) < 2e-3


def test_c3d_plates_match_ezc3d_module(c3d_walks, lab):
    """Our type-2 plate math against ezc3d's own force-platform module (lab frame), on files
    with a non-zero FORCE_PLATFORM:ORIGIN (walking2/5) and with a zero one."""
    from slipfit.fits.ingest.io.c3d import read_c3d
    for path in (c3d_walks / "walking2.c3d", c3d_walks / "walking5.c3d",
                 _trial(lab, "2014004_C5_01")[4]):
        rec = _quiet(read_c3d, path)
        ref = lf.c3d_plates_ezc3d(path)
        R = rec.rotation
        assert np.allclose(np.abs(R), np.round(np.abs(R)))  # axis-aligned
        for p, q in zip(rec.plates, ref["plates"]):
            assert np.allclose(R.T @ p.force, q["force"], atol=1e-6)
            ok = q["force"][2] > 20.0
            assert np.allclose((R.T @ p.cop)[:, ok], q["cop"][:, ok], atol=1e-6)


def test_opensim_core_c3d_walks_ingest_with_given_mass(c3d_walks):
    """walking2/5 (no mass stated): ingested with a given mass.  One contact of each file is not
    wholly on its plate (the heel marker lies 12-16 cm behind the plate's rear edge all through
    mid-stance, the plate sees the forefoot only): it is left out and named, its foot's plate
    quantities are missing; the other contact's stance equals the independent 20 N contact of
    ezc3d's plate data; the walking speed equals the pelvis markers' mean velocity computed here."""
    import ezc3d
    for name in ("walking2.c3d", "walking5.c3d"):
        path = c3d_walks / name
        s = _quiet(ingest, [path], 75.0)
        Subject.from_dict(s)
        P = s["provenance"]
        cont = P["plate_contacts"][0]
        partial = [c for c in cont if c["status"] == "partial"]
        whole = [c for c in cont if c["status"] == "whole"]
        assert len(partial) == 1 and len(whole) == 1
        assert "heel marker" in partial[0]["reason"]
        pf, wf = partial[0]["foot"], whole[0]["foot"]
        assert pf != wf and "mass_check" in P["missing"] and f"stance_time.{pf}" in P["missing"]
        ref = lf.c3d_plates_ezc3d(path)
        fz = ref["plates"][whole[0]["plate"] - 1]["force"][2]
        (td, lo), = lf.contacts(ref["t"], fz)
        assert s["targets"]["stance_time"] == {wf: pytest.approx(lo - td, abs=1e-3)}
        # speed: the mean forward velocity (central differences) of the pelvis centre (mean of
        # the four pelvis markers, all present there) over the plate contact; walking along the
        # lab's +x (walking2) or -x (walking5), so its magnitude
        c = ezc3d.c3d(str(path))
        labels = c["parameters"]["POINT"]["LABELS"]["value"]
        pts = c["data"]["points"][:3] / 1000.0
        pel = np.mean([pts[:, labels.index(m), :] for m in ("LASI", "RASI", "LPSI", "RPSI")], axis=0)
        tp = np.arange(pts.shape[2]) / c["header"]["points"]["frame_rate"]
        inside = (tp >= td) & (tp <= lo)
        assert np.isfinite(pel[:, inside]).all()
        v = np.mean(np.gradient(pel[0], tp)[inside])
        assert s["speed_mps"] == pytest.approx(abs(v), rel=0.02)


def test_unsupported_plate_type_is_a_clear_error(c3d_walks, tmp_path):
    import ezc3d
    c = ezc3d.c3d(str(c3d_walks / "walking2.c3d"))
    c["parameters"]["FORCE_PLATFORM"]["TYPE"]["value"] = np.array([2, 6])
    bad = tmp_path / "type6.c3d"
    c.write(str(bad))
    with pytest.raises(IngestError, match=r"type6\.c3d: force plate 2 is type 6.*types 2, 4"):
        _quiet(ingest, [bad], 75.0)
    r = subprocess.run([sys.executable, "-m", "slipfit", "ingest", str(bad), "--mass", "75",
                        "--out", str(tmp_path / "s.json")], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "type 6" in r.stderr


def test_c3d_without_ezc3d_is_one_line(lab, tmp_path, monkeypatch):
    """ezc3d is an optional extra: without it a .c3d gives one line naming the file and the
    package to install (the .mot route needs no ezc3d)."""
    c3d = _trial(lab, "2014001_C4_05")[4]
    monkeypatch.setitem(sys.modules, "ezc3d", None)  # "import ezc3d" raises ImportError
    with pytest.raises(IngestError, match=r"2014001_C4_05\.c3d: reading C3D files needs ezc3d.*"
                                          r"pip install 'slipfit\[c3d\]'"):
        ingest([c3d], 67.0)


# ---------------------------------------------------------------------- bad files: one line
def _write_mot_like(src: Path, dst: Path, edit) -> None:
    lines = src.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    names = lines[k + 1].split()
    rows = [ln.split() for ln in lines[k + 2:] if ln.strip()]
    edit(names, rows)
    dst.write_text("\n".join(lines[:k + 2] + ["\t".join(r) for r in rows]) + "\n")


def _cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slipfit", *map(str, args)], capture_output=True,
                          text=True)


def _zero(cols):
    def edit(names, rows):
        for c in cols:
            j = names.index(c)
            for r in rows:
                r[j] = "0.0"
    return edit


@pytest.mark.parametrize("case", ["plate_never_loaded", "no_usable_contact", "markers_missing",
                                  "mass_off"])
def test_bad_files_one_line_exit_2(lab, tmp_path, case):
    """Bad files: ONE line naming the file, the foot and the reason, exit 2, no traceback."""
    _, mot, xml, trc, c3d = _trial(lab, "2014001_C4_05")
    mass = 67.0
    feet = lf.read_feet(xml)  # foot -> "ground_force_N_"
    if case in ("plate_never_loaded", "no_usable_contact"):
        pre = [feet["L"]] if case == "plate_never_loaded" else list(feet.values())
        bad = tmp_path / "bad_grf.mot"
        _write_mot_like(mot, bad, _zero([p + a for p in pre for a in ("vx", "vy", "vz", "px", "py", "pz")]))
        args = [bad, xml, trc]
        want = (r"bad_grf\.mot: foot L: never on a plate" if case == "plate_never_loaded"
                else r"bad_grf\.mot: no usable contact: foot R: .*foot L: ")
    elif case == "markers_missing":
        import ezc3d
        c = ezc3d.c3d(str(c3d))
        labels = c["parameters"]["POINT"]["LABELS"]["value"]
        c["parameters"]["POINT"]["LABELS"]["value"] = [f"M{i}" for i in range(len(labels))]
        bad = tmp_path / "nomarkers.c3d"
        c.write(str(bad))
        args = [bad]
        want = r"nomarkers\.c3d: plate 1: no foot markers .* --plates R,L"
    else:
        args = [mot, xml, trc]
        mass = 55.0
        want = (r"2014001_C4_05_grf\.mot: mass from the vertical force \(.*the step L -> R \(foot R "
                r"leading\).*\) .* differs from the stated 55\.00 kg by \+2\d\.\d+ %")
    with pytest.raises(ValueError, match=want):
        _quiet(ingest, args, mass)
    r = _cli("ingest", *args, "--mass", mass, "--out", tmp_path / "s.json")
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert str(args[0].name) in r.stderr and not (tmp_path / "s.json").exists()


def test_plate_feet_given_instead_of_markers(lab, tmp_path):
    """The same markerless C3D ingests when the plates' feet are given (--plates L,R)."""
    import ezc3d
    name, mot, xml, trc, c3d = _trial(lab, "2014001_C4_05")
    c = ezc3d.c3d(str(c3d))
    labels = c["parameters"]["POINT"]["LABELS"]["value"]
    c["parameters"]["POINT"]["LABELS"]["value"] = [f"M{i}" for i in range(len(labels))]
    bad = tmp_path / "nomarkers.c3d"
    c.write(str(bad))
    f = lf.trial_facts(mot, xml, trc, 67.0)
    # plate 1 -> L, plate 2 -> R (what the .xml says for this trial); the walking direction
    # comes from the order of the plate contacts
    s = _quiet(ingest, [bad], 67.0, plates=["L", "R"], height_m=1.66)
    for foot in ("R", "L"):
        assert s["targets"]["stance_time"][foot] == pytest.approx(f.stance[foot], rel=0.02)
    assert "speed" in s["provenance"]["missing"] and "com" in s["provenance"]["missing"]
    assert s["provenance"]["leg_length"]["source"].startswith("height")


# ---------------------------------------------------------------------- plots
def test_plot_per_trial(lab, tmp_path):
    _, mot, xml, trc, c3d = _trial(lab, "2014001_C4_05")
    out = tmp_path / "s.json"
    r = _cli("ingest", c3d, "--mass", 67, "--out", out, "--plot")
    assert r.returncode == 0, r.stderr
    png = out.with_suffix(".png")
    assert png.exists() and png.stat().st_size > 20_000
    s = json.loads(out.read_text())
    Subject.from_dict(s)
