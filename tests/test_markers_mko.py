"""The leg, its calibration from a static trial and the per-frame MKO, on synthetic and real captures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_says

from kneeopt.cli import main
from kneeopt.errors import DataError
from kneeopt.io.markers import MarkerTrial
from kneeopt.kinds.markers.calibrate import calibrate
from kneeopt.kinds.markers.markerset import read_marker_set
from kneeopt.kinds.markers.mko import fit_trial, initial_configuration
from kneeopt.kinds.markers.synthetic import (
    LANDMARKS,
    LINKS,
    STATIC,
    recovery_table,
    synthetic_leg,
    synthetic_marker_set,
    synthetic_static,
)
from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.kinematics.state import Kinematics
from kneeopt.leg.anatomy import harrington_hip_centre, pelvis_frame, thigh_frame
from kneeopt.leg.build import hinge_knee_text, leg_urdf
from kneeopt.leg.human import human_leg
from kneeopt.model import parse_mechanism
from kneeopt.nlp import FreeParameter, MarkerTerm, Problem, Sample, build_nlp, solve_nlp
from kneeopt.units import DEG, MM

ROOT = Path(__file__).resolve().parents[1]
SPHERICAL = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"

ARREDONDO = ROOT / "urdf" / "arredondo2019_rrpp_4sps.urdf"


def marker_set():
    return synthetic_marker_set()


def static_trial(n=4):
    return synthetic_static(n)


def leg_for(knee_text, name):
    sl = synthetic_leg(knee_text, name)
    return sl.knee, sl.marker_set, sl.calibration, sl.leg


def knee_gs(leg, Q):
    kin = Kinematics(leg)
    T = np.array([kin.update(q, False).relative_pose(leg.fixed_link, leg.moving_link) for q in Q])
    return leg.anatomy.grood_suntay(T, leg.fixed_link, leg.moving_link)


def synthetic_motion(leg, knee, cal, flexion_deg, rng):
    """Configurations of the leg: the static pose with the knee at ``flexion_deg`` (the knee mechanism's own
    flexion), the hip and ankle turned and the whole leg moved; and the markers they put in the lab."""
    labels = list(LINKS)
    st = synthetic_static(1, knee.anatomy.side)
    q_static = initial_configuration(leg, knee, cal, st.subset(labels).positions[0], labels)
    pm, kpm = leg.pinocchio, knee.pinocchio
    solver = ClosedLoopSolver(knee, "flexion")
    Q = []
    for k, a in enumerate(flexion_deg):
        q = q_static.copy()
        qk = solver.solve(a * DEG).q
        for name, js in kpm.joints.items():
            q[pm.joints[name].idx_q:pm.joints[name].idx_q + js.nq] = qk[js.idx_q:js.idx_q + js.nq]
        for jn in ("hip", "ankle"):
            js = pm.joints[jn]
            v = rng.normal(scale=0.15, size=3)
            import pinocchio as pin

            q[js.idx_q:js.idx_q + 4] = pin.Quaternion(pin.exp3(v)).coeffs()
        js = pm.joints["leg_root"]
        q[js.idx_q] += 0.05 * k
        Q.append(q)
    Q = np.array(Q)
    kin = Kinematics(leg)
    P = np.array([[kin.update(q, False).position(m) for m in labels] for q in Q])
    return Q, MarkerTrial(tuple(labels), P, 100.0, np.arange(len(Q)) / 100.0, "synthetic_trial")


# --------------------------------------------------------------------------- anatomy and the leg


def test_pelvis_frame_and_harrington_hip_centre():
    ra, la, rp, lp = (np.array(STATIC[m]) for m in ("RASI", "LASI", "RPSI", "LPSI"))
    T = pelvis_frame(ra, la, (rp + lp) / 2)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) > 0 and R[2, 2] > 0.99 and R[0, 0] > 0.99  # z right, x forward
    # PW = 240 mm, PD = |mid-ASIS - mid-PSIS| = 161.2 mm: Harrington et al. 2007 by hand
    pd = np.linalg.norm((ra + la) / 2 - (rp + lp) / 2) * 1e3
    c = harrington_hip_centre(ra, la, (rp + lp) / 2) * 1e3
    np.testing.assert_allclose(c, [-0.24 * pd - 9.9, -0.30 * 240 - 10.9, 0.33 * 240 + 7.3], atol=1e-9)
    assert harrington_hip_centre(ra, la, (rp + lp) / 2, "left")[2] == pytest.approx(-c[2] * 1e-3)
    Tt = thigh_frame(T[:3, :3] @ c * 1e-3 + T[:3, 3], STATIC["RKNE"], STATIC["RMKN"])
    assert Tt[:3, 1] @ np.array([0, 1, 0]) > 0.9  # y up the femur
    with pytest.raises(DataError, match="degenerate"):
        thigh_frame([0, 1, 0], [0, 0, 0], [0, 0, 0])


def test_human_model_meshes_resolved():
    h = human_leg("right")
    np.testing.assert_allclose(h.knee_in_thigh, [0, -0.439, 0])
    assert "package://" not in "".join(h.visuals.values())
    import re

    for f in re.findall(r'filename="([^"]+)"', h.visuals["right_upperleg"]):
        assert Path(f).is_file()


KNEES = {"hinge": None, "spherical": SPHERICAL, "4dof": ARREDONDO}


def knee_text(name):
    return hinge_knee_text() if KNEES[name] is None else KNEES[name].read_text()


@pytest.mark.parametrize("name", list(KNEES))
def test_leg_tree_floating_root_and_static_pose(name):
    text = knee_text(name)
    knee, ms, cal, leg = leg_for(text, name)
    pm = leg.pinocchio
    assert leg.root_link == "ground" and leg.joint("leg_root").type == "floating"
    # 6 of the root, 3 at the hip, 3 at the ankle, and the knee's own
    assert pm.model.nv == 12 + knee.pinocchio.model.nv
    side = knee.anatomy.side  # seed 001's knee is a left knee: its leg is the mirrored one
    assert leg.anatomy.femur == f"{side}_upperleg" and leg.anatomy.tibia == f"{side}_lowerleg"
    # the calibration: sizes, and the static pose is a pose of the leg (markers reproduced exactly)
    assert cal.sizes_m["epicondyles"] == pytest.approx(0.10)
    labels = list(LINKS)
    st = synthetic_static(1, side)
    q = initial_configuration(leg, knee, cal, st.subset(labels).positions[0], labels)
    kin = Kinematics(leg).update(q, False)
    err = max(np.linalg.norm(kin.position(m) - st.marker(m)[0]) for m in labels)
    assert err < 1e-12
    np.testing.assert_allclose(knee_gs(leg, [q])[0], cal.static_knee, atol=1e-9)
    assert np.linalg.norm(kin.position("hip_thigh") - kin.position("hip_pelvis")) < 1e-12


# --------------------------------------------------------------------------- the marker term


def test_marker_term_gradient_zero_at_match_and_missing(rng):
    mech = parse_mechanism(SPHERICAL.read_text(), "knee")
    alphas = np.array([10.0, 40.0]) * DEG
    Q = np.array([s.q for s in ClosedLoopSolver(mech, "flexion").track(alphas, find_intervals=False).solutions])
    kin = Kinematics(mech)
    names = ["B1", "B2", "A3f"]
    P = np.array([[kin.update(q, False).position(m) for m in names] for q in Q])
    term = MarkerTerm(names, P, weights=[[1.0, 2.0, 0.5], [1.0, 1.0, 1.0]])
    free = [FreeParameter(n, mech.value(n) - 3 * MM, mech.value(n) + 3 * MM) for n in ("b1f_x", "a3f_z")]
    b = build_nlp(Problem(mech, [Sample(q, a) for q, a in zip(Q, alphas)], free, [term], driver="flexion"))
    assert b.objective(b.x0) < 1e-20
    x = b.x0 + rng.normal(scale=0.05, size=b.n_variables)
    g = np.array(b.function("grad_f")(x)).ravel()
    h = 1e-6
    for i in range(b.n_variables):
        e = np.zeros(b.n_variables)
        e[i] = h
        fd = (b.objective(x + e) - b.objective(x - e)) / (2 * h)
        assert abs(fd - g[i]) <= 1e-5 * max(1.0, abs(g[i])), b.variables[i].name
    # a missing marker (NaN) weighs zero: the objective is that of the others
    f_all = b.objective(x)
    P2 = P.copy()
    P2[1, 1] = np.nan
    b.set_data(term.frame_data(P2, [[1.0, 2.0, 0.5], [1.0, 1.0, 1.0]]))
    f_gap = b.objective(x)
    assert np.isfinite(f_gap) and f_gap < f_all - 1e-9  # the marker's share is gone
    P3 = P.copy()
    P3[1, 1] += 0.5  # anywhere at all: a marker weighing zero does not count
    b.set_data(term.frame_data(P3, [[1.0, 2.0, 0.5], [1.0, 0.0, 1.0]]))
    assert b.objective(x) == pytest.approx(f_gap, rel=1e-12)
    with pytest.raises(DataError, match="shape"):
        MarkerTerm(names, P[:, :2])


# --------------------------------------------------------------------------- MKO


@pytest.mark.parametrize("name", list(KNEES))
def test_mko_recovers_a_known_motion_with_gaps(name, rng):
    text = knee_text(name)
    knee, ms, cal, leg = leg_for(text, name)
    flex = [0.0, 15.0, 30.0, 45.0, 60.0, 50.0]
    Q, trial = synthetic_motion(leg, knee, cal, flex, rng)
    P = trial.positions.copy()
    P[1, trial.index("RTH2")] = np.nan  # a gap: the thigh keeps 3 markers
    P[3, trial.index("RTH1")] = np.nan  # two gaps: the thigh has 2 of 3 -> reported, not guessed
    P[3, trial.index("RTH2")] = np.nan
    gappy = MarkerTrial(trial.labels, P, trial.rate_hz, trial.time_s, "gappy")
    fit = fit_trial(leg, knee, cal, gappy, ms)
    assert fit.status[3].startswith(f"skipped: {knee.anatomy.side}_upperleg has 2 of 3")
    assert [s.frame for s in fit.shortages] == [3]
    ok = fit.solved
    assert ok.sum() == 5 and np.isnan(fit.configurations[3]).all()
    assert np.nanmax(fit.closure_mm[ok]) < 1e-9
    assert np.nanmax(fit.marker_mm[ok]) < 1e-5  # exact data: the model markers meet the measured ones
    assert np.isnan(fit.marker_mm[1, trial.labels.index("RTH2")])
    np.testing.assert_allclose(knee_gs(leg, fit.configurations[ok]), knee_gs(leg, Q[ok]), atol=1e-7)


def test_synthetic_recovery_table():
    """Seed 000's knee as the truth, 1 mm noise, with and without the soft-tissue artefact: MKO with the true
    mechanism recovers the knee best; the hinge cannot follow the true knee's coupled adduction."""
    clean = recovery_table(SPHERICAL.read_text(), n=20, artefact=False)
    sta = recovery_table(SPHERICAL.read_text(), n=20, artefact=True)
    for table in (clean, sta):
        true, hinge = table["MKO, true knee"], table["MKO, hinge knee"]
        assert true["solved"] == 20
        for k in ("alpha_deg", "beta_deg", "gamma_deg", "px_mm", "py_mm", "pz_mm"):
            assert true[k] < table["six free DoF per segment (Horn/SVD)"][k], k
        assert hinge["beta_deg"] > 5 * true["beta_deg"]
    assert clean["MKO, true knee"]["alpha_deg"] < 0.5 and clean["MKO, true knee"]["px_mm"] < 0.2
    # the artefact costs every method, most of all the segments fitted alone
    assert sta["six free DoF per segment (Horn/SVD)"]["py_mm"] > clean["six free DoF per segment (Horn/SVD)"]["py_mm"]


def test_frame_solver_agrees_with_solve_nlp(rng):
    from kneeopt.kinds.markers.mko import FrameSolver

    knee, ms, cal, leg = leg_for(SPHERICAL.read_text(), "spherical")
    Q, trial = synthetic_motion(leg, knee, cal, [30.0], rng)
    labels = list(trial.labels)
    q0 = initial_configuration(leg, knee, cal, synthetic_static(1).subset(labels).positions[0], labels)
    P = trial.positions + rng.normal(scale=2e-3, size=trial.positions.shape)
    built = build_nlp(Problem(leg, [Sample(q0)], [], [MarkerTerm(labels, P)], closures=True))
    ref = solve_nlp(built)
    status, iters, q, viol = FrameSolver(built).solve(q0)
    assert status == ref.status == "solved" and iters == ref.iterations
    np.testing.assert_allclose(q, ref.configurations[0], atol=1e-12)
    assert viol == pytest.approx(ref.constraint_violation, abs=1e-15) and viol < 1e-9


def test_mko_with_noise_is_close(rng):
    knee, ms, cal, leg = leg_for(hinge_knee_text(), "hinge")
    Q, trial = synthetic_motion(leg, knee, cal, [5.0, 35.0, 65.0], rng)
    noisy = MarkerTrial(trial.labels, trial.positions + rng.normal(scale=1e-3, size=trial.positions.shape),
                        trial.rate_hz, trial.time_s, "noisy")
    fit = fit_trial(leg, knee, cal, noisy, ms)
    assert fit.solved.all()
    rms = np.sqrt(np.mean(fit.marker_mm ** 2))
    assert 0.3 < rms < 2.0  # 1 mm noise per coordinate: residuals of that order, not zero
    err = np.degrees(knee_gs(leg, fit.configurations)[:, 0] - knee_gs(leg, Q)[:, 0])
    assert np.abs(err).max() < 3.0


# --------------------------------------------------------------------------- the problem kind


def trc(path, trial):
    from test_markers_io import trc_text

    rows = [[None if not np.isfinite(v) else round(float(v) * 1e3, 6) for v in p.reshape(-1)] for p in trial.positions]
    path.write_text(trc_text(list(trial.labels), rows, rate=trial.rate_hz))
    return path


def write_problem(tmp_path, rng, extra=""):
    knee, ms, cal, leg = leg_for(SPHERICAL.read_text(), "spherical")
    Q, trial = synthetic_motion(leg, knee, cal, [0.0, 20.0, 40.0, 60.0], rng)
    trc(tmp_path / "trial.trc", trial)
    trc(tmp_path / "static.trc", static_trial())
    lm = "\n".join(f'{k} = {json.dumps(v)}' for k, v in LANDMARKS.items())
    mk = "\n".join(f'"{m}" = {{ link = "{ln}" }}' for m, ln in LINKS.items())
    (tmp_path / "ms.toml").write_text(f'side = "right"\n[segments]\nright_foot = 3\n[landmarks]\n{lm}\n[markers]\n{mk}\n')
    p = tmp_path / "p.toml"
    p.write_text(f'kind = "markers"\ntrial = "trial.trc"\nmarker_set = "ms.toml"\n{extra}\n[static]\n'
                 f'trial = "static.trc"\n[knee]\nmechanism = "{SPHERICAL}"\n')
    return p, leg, Q


def test_solve_markers_problem(tmp_path, rng, capsys):
    p, leg, Q = write_problem(tmp_path, rng)
    assert main(["solve", str(p), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    out = tmp_path / "out"
    r = json.loads((out / "result.json").read_text())
    assert r["status"] == "solved" and r["frames"]["solved"] == 4
    assert r["closure_residual_max_mm"] < 1e-9 and r["marker_rms_mm"] < 1e-3  # TRC rounds to 1 nm
    from kneeopt.motion import Motion

    m = Motion.from_csv(out / "motion.csv")
    np.testing.assert_allclose(m.grood_suntay(), knee_gs(leg, Q), atol=1e-6)
    assert (out / "knee_angles.png").is_file() and (out / "marker_residuals.png").is_file()
    from kneeopt.io.sto import read_sto

    mot = read_sto(out / "knee.mot")
    assert mot.columns[:2] == ["time", "knee_flexion"] and mot.header.get("inDegrees") == "yes"
    np.testing.assert_allclose(mot.data[:, 1], np.degrees(m.grood_suntay()[:, 0]), atol=1e-7)
    head = (out / "marker_residuals.csv").read_text().splitlines()[0]
    assert head.startswith("frame,time_s,status,closure_mm,RASI_mm")


def test_knee_scaled_by_the_epicondyle_width(tmp_path, rng):
    """The mechanism made for a 50 mm knee on a subject of 100 mm epicondyle width: every length doubles, and
    the fit still closes the loops."""
    from kneeopt import solve

    p, leg, Q = write_problem(tmp_path, rng, extra="every = 2")
    p.write_text(p.read_text() + "epicondyle_width_mm = 50.0\n")
    rep = solve(p, tmp_path / "scaled")
    r = json.loads((tmp_path / "scaled" / "result.json").read_text())
    assert rep.status == "solved" and r["calibration"]["knee_scale"] == pytest.approx(2.0)
    knee = rep.result.knee
    base = parse_mechanism(SPHERICAL.read_text(), "base")
    assert knee.value("d11") == pytest.approx(2 * base.value("d11")) and knee.value("a3_y") == pytest.approx(
        2 * base.value("a3_y"))
    assert r["closure_residual_max_mm"] < 1e-9
    assert_says("\n".join(rep.lines), "knee scaled by 2.0000")  # to 1e-4


def test_markers_problem_failures(tmp_path, rng, capsys):
    p, _, _ = write_problem(tmp_path, rng, extra="colour = 1")
    assert main(["solve", str(p), "--out", str(tmp_path / "o1")]) == 1
    assert "key 'colour': unknown key" in capsys.readouterr().err
    p, _, _ = write_problem(tmp_path, rng, extra="frames = [3, 1]")
    assert main(["solve", str(p), "--out", str(tmp_path / "o2")]) == 1
    assert "key 'frames'" in capsys.readouterr().err
    p, _, _ = write_problem(tmp_path, rng)
    p.write_text(p.read_text() + "[solver]\nmax_iter = 0\n")
    assert main(["solve", str(p), "--out", str(tmp_path / "o3"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "no frame was solved (frame 1: maximum iterations exceeded)" in err


# --------------------------------------------------------------------------- real captures


@pytest.mark.shared_data
def test_shipped_jam_hinge_problem(shared_data, tmp_path):
    from kneeopt import solve

    rep = solve(ROOT / "problems" / "jam_lenhart2015_overground_hinge.toml", tmp_path / "out")
    assert rep.status == "solved"
    r = json.loads((tmp_path / "out" / "result.json").read_text())
    assert r["frames"]["solved"] == 515 and r["closure_residual_max_mm"] < 1e-9
    lo, hi = r["knee_ranges"]["alpha_deg"]
    assert hi - lo > 50  # walking: the knee flexes by some 60 deg in swing
    assert r["marker_rms_mm"] < 20


@pytest.mark.shared_data
def test_static_trial_fits_itself(shared_data):
    from dataclasses import replace

    from kneeopt.kinds.markers.kind import run_markers
    from kneeopt.kinds.registry import load_problem

    lp = load_problem(ROOT / "problems" / "jam_lenhart2015_overground_spherical.toml")
    spec = replace(lp.spec, trial=lp.spec.static, frames=(0, 1203), every=300)
    res = run_markers(spec)
    assert res.status == "solved"
    gs = res.motion.grood_suntay()
    np.testing.assert_allclose(gs.mean(axis=0)[:3], res.calibration.static_knee[:3], atol=0.5 * DEG)
    assert np.nanmean(res.fit.marker_mm) < 2.0


@pytest.mark.shared_data
def test_marker_set_file_errors(tmp_path):
    ms = read_marker_set(ROOT / "data" / "jam_lenhart2015_markerset.toml")
    assert len(ms.markers) == 16 and ms.min_markers["right_foot"] == 2
    bad = tmp_path / "ms.toml"
    bad.write_text('[landmarks]\nright_asis = "A"\n[markers]\nX = { link = "femur" }\n')
    with pytest.raises(DataError, match="left_asis"):
        read_marker_set(bad)


def test_left_leg_mirrors_the_right():
    """A left leg that mirrors the right one (z -> -z) gives the same knee angles and translations
    (docs/conventions.md), in the calibration and in the fit; a right knee mechanism on it is refused."""
    from kneeopt.kinds.markers.markerset import marker_set_from_table
    from kneeopt.kinds.registry import Table

    right = synthetic_leg(hinge_knee_text(), "hinge")
    flip = {"right_asis": "left_asis", "left_asis": "right_asis", "right_psis": "left_psis", "left_psis": "right_psis"}
    landmarks = {flip.get(k, k): v for k, v in LANDMARKS.items()}
    links = {m: ln.replace("right_", "left_") for m, ln in LINKS.items()}
    ms = marker_set_from_table(Table({"side": "left", "landmarks": landmarks, "segments": {"left_foot": 3},
                                      "markers": {m: {"link": ln} for m, ln in links.items()}}, Path("left.toml")))
    st = synthetic_static()
    mirrored = MarkerTrial(st.labels, st.positions * np.array([1.0, 1.0, -1.0]), st.rate_hz, st.time_s, "mirrored")
    knee = parse_mechanism(hinge_knee_text(side="left"), "hinge_left")
    cal = calibrate(mirrored, ms, knee)
    np.testing.assert_allclose(cal.static_knee, right.calibration.static_knee, atol=1e-12)
    assert cal.sizes_m == pytest.approx(right.calibration.sizes_m)
    leg = parse_mechanism(leg_urdf(hinge_knee_text(side="left"), knee, cal.geometry), "leg_left")
    fit = fit_trial(leg, knee, cal, mirrored, ms)
    assert fit.solved.all() and np.nanmax(fit.marker_mm) < 1e-5
    np.testing.assert_allclose(knee_gs(leg, fit.configurations), np.tile(cal.static_knee, (4, 1)), atol=1e-7)
    with pytest.raises(DataError, match="is a right knee, but the leg of left.toml is the left one"):
        calibrate(mirrored, ms, parse_mechanism(SPHERICAL.read_text(), "spherical"))


# --------------------------------------------------------------------------- the whole-trial NLP


def test_whole_trial_fit_on_the_synthetic_walk():
    """With a small smoothness weight the whole-trial NLP reproduces the per-frame fit; with the artefact and a
    weight of 1 per deg (or mm) of second difference it recovers the knee's angles no worse; every frame closes."""
    from kneeopt.kinds.markers.synthetic import whole_trial_table

    t = whole_trial_table(SPHERICAL.read_text(), smoothness=(1e-3, 1.0), n=40)
    pf, small, one = t["per frame"], t["whole trial, smoothness 0.001"], t["whole trial, smoothness 1"]
    for row in (small, one):
        assert row["solved"] == 40 and row["closure_max_mm"] < 1e-9
    for k in ("alpha_deg", "beta_deg", "gamma_deg", "px_mm", "py_mm", "pz_mm"):
        assert small[k] == pytest.approx(pf[k], rel=1e-3, abs=1e-4), k
    for k in ("alpha_deg", "beta_deg", "gamma_deg"):
        assert one[k] <= pf[k], k
    # the per-frame fit is each frame's least squares: smoothing can only raise the marker RMS
    assert pf["marker_rms_mm"] <= small["marker_rms_mm"] + 1e-6 and small["marker_rms_mm"] < one["marker_rms_mm"]


def test_whole_trial_runs_break_at_a_skipped_frame_and_windows(rng):
    from kneeopt.kinds.markers.mko import fit_whole_trial

    knee, ms, cal, leg = leg_for(SPHERICAL.read_text(), "spherical")
    Q, trial = synthetic_motion(leg, knee, cal, [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0], rng)
    P = trial.positions.copy()
    P[3, trial.index("RTH1")] = np.nan  # the thigh keeps 2 of 3: frame 3 is skipped, not interpolated
    P[3, trial.index("RTH2")] = np.nan
    gappy = MarkerTrial(trial.labels, P, trial.rate_hz, trial.time_s, "gappy")
    fit = fit_whole_trial(leg, knee, cal, gappy, ms, smoothness=1e-3)
    assert fit.status[3].startswith("skipped") and np.isnan(fit.configurations[3]).all()
    assert fit.solved.sum() == 6 and np.nanmax(fit.closure_mm[fit.solved]) < 1e-9
    (nlp,) = fit.whole_trial["nlps"]
    assert nlp["samples"] == 6 and nlp["status"] == "solved"
    # exact markers, a hip and an ankle turned at random from frame to frame, a small weight: near the truth
    np.testing.assert_allclose(knee_gs(leg, fit.configurations[fit.solved]), knee_gs(leg, Q[fit.solved]), atol=1e-4)
    win = fit_whole_trial(leg, knee, cal, gappy, ms, smoothness=1.0, window=4)
    assert [n["samples"] for n in win.whole_trial["nlps"]] == [4, 2] and win.solved.sum() == 6


def test_whole_trial_problem_file(tmp_path, rng, capsys):
    p, leg, Q = write_problem(tmp_path, rng, extra='[mko]\nmethod = "whole_trial"\nsmoothness = 0.5\n')
    assert main(["solve", str(p), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    r = json.loads((tmp_path / "out" / "result.json").read_text())
    assert r["status"] == "solved" and r["method"] == "whole_trial" and r["frames"]["solved"] == 4
    assert r["whole_trial"]["smoothness_weight"] == 0.5 and r["closure_residual_max_mm"] < 1e-9
    closures = [float(row.split(",")[3]) for row in (tmp_path / "out" / "marker_residuals.csv").read_text().splitlines()[1:]]
    assert len(closures) == 4 and max(closures) < 1e-9  # per frame
    for extra, words in (('[mko]\nmethod = "smooth"\n', "key 'mko.method': 'smooth' is not valid; valid: per_frame, whole_trial"),
                         ('[mko]\nsmoothness = 1.0\n', "key 'mko.smoothness': is a setting of method = 'whole_trial'"),
                         ('[mko]\nmethod = "whole_trial"\nwindow = 1\n', "key 'mko.window': one frame per NLP"),
                         ('[mko]\nmethod = "whole_trial"\nsmoothness = -1\n', "key 'mko.smoothness': -1 is below"),
                         ('[mko]\nmethod = "whole_trial"\nsmooth = 1\n', "key 'mko.smooth': unknown key")):
        p, _, _ = write_problem(tmp_path, rng, extra=extra)
        assert main(["solve", str(p), "--out", str(tmp_path / "bad")]) == 1
        err = capsys.readouterr().err
        assert f"{p}: " in err and words in err, err


@pytest.mark.shared_data
def test_whole_trial_on_the_jam_walk(shared_data, tmp_path):
    """The shipped whole-trial problem on 41 frames of the real walk: every frame closes to 1e-9 mm, and its
    marker RMS is at least the per-frame fit's (each frame's least squares) and close to it."""
    from kneeopt import solve

    rep = solve(ROOT / "problems" / "jam_lenhart2015_overground_spherical_whole_trial.toml", tmp_path / "whole")
    assert rep.status == "solved"
    r = json.loads((tmp_path / "whole" / "result.json").read_text())
    assert r["method"] == "whole_trial" and r["frames"]["solved"] == 41 and r["closure_residual_max_mm"] < 1e-9
    from dataclasses import replace

    from kneeopt.kinds.markers.kind import run_markers

    per_frame = run_markers(replace(rep.result.spec, method="per_frame"))
    d = per_frame.fit.marker_mm
    rms = float(np.sqrt(np.nanmean(d * d)))
    assert rms - 1e-6 <= r["marker_rms_mm"] < rms + 1.0
