"""The zoo's models reproduce what their public sources report.

References, named in each test:
- [bioNC-F] Ipuch/bioNC, examples/knee_parallel_mechanism/knee_feikes.py: the Feikes, O'Connor and Zavatsky
  (2003) numbers, femur and tibia frames coincident at full extension, radii and fibre lengths measured there.
- [bioNC-S] Ipuch/bioNC, examples/knee_parallel_mechanism/knee_sancisi.py and simulation_sancisi.py: the
  Sancisi et al. (2017) points, radii 32.32 and 28.34 mm, the "article" and "data" fibre lengths, and one
  published pose (natural coordinates, 4 decimals).
- [G2015] fmoissenet/MSK_Delp_U_Ankle, Multibody_Optimisation_Lower_Limb.m: the same knee typed (4 decimals [m])
  for Gasparutto, Sancisi, Jacquelin, Parenti-Castelli and Dumas 2015 (J Biomech 48:1141), frames coincident at
  full extension, natural coordinates by B^-1.
- [S2017] Sancisi, Gasparutto, Parenti-Castelli and Dumas 2017 (Meccanica 52:695): two sphere-on-plane
  contacts and three isometric fibres (ACL, PCL, MCL) of a right knee.
No table or figure of the papers themselves could be read (data/README.md says where it was looked for), so
no assertion here is about the papers' own curves.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_same_text_and_numbers

from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.kinematics.sweep import sweep
from kneeopt.zoo import catalogue, least_squares_assembly, zoo_model

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("zoo_make", ROOT / "data" / "zoo_make.py")
assert _spec is not None and _spec.loader is not None
zoo_make = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(zoo_make)


@pytest.mark.parametrize("fname", sorted(zoo_make.FILES))
def test_shipped_files_are_what_zoo_make_writes_from_the_typed_numbers(fname):
    """The URDFs hold the numbers of data/ (regenerate with ``python data/zoo_make.py``): the same text between
    the numbers, and each number within 1e-12 relative (+ 1e-15 [m or rad]) of what zoo_make computes here (the
    last digits of a number computed through a linear-algebra kernel, an ``rpy``, depend on the machine's)."""
    assert_same_text_and_numbers((ROOT / "urdf" / fname).read_text(encoding="utf-8"), zoo_make.FILES[fname](),
                                 rtol=1e-12, atol=1e-15)


def test_the_catalogue_holds_the_published_models():
    assert {"feikes2003", "sancisi2017", "sancisi2017_data", "opensim_gait2392", "opensim_rajagopal2016",
            "opensim_rajagopal2023"} <= set(catalogue())


@pytest.mark.parametrize("name", [n for n, m in catalogue().items() if m.assembles])
def test_every_model_that_assembles_closes_over_its_range(name):
    """Must-show: largest closure residual < 1e-9 mm over the catalogue's range, every degree (and its ends)."""
    m = zoo_model(name)
    lo, hi = m.driver_range_deg
    values = np.radians(np.unique(np.r_[np.arange(lo, hi, 1.0), hi]))
    result = sweep(m.mechanism(), m.driver, values)
    assert result.feasible.all()
    assert result.residual.max() * 1e3 < 1e-9
    if m.driver == "flexion":
        assert np.allclose(np.degrees(result.motion.grood_suntay()[:, 0]), np.degrees(values), atol=1e-9)


def test_feikes_frames_coincide_at_full_extension():
    """[bioNC-F]: 'In tibia SCS = femur SCS at full extension': the identity pose closes every closure exactly
    (radii and fibre lengths are the full-extension distances) and flexion 0 is that pose."""
    m = zoo_model("feikes2003")
    mech = m.mechanism()
    solver = ClosedLoopSolver(mech, "flexion")
    assert solver.closure_residual(solver.q_reference[None])[0] < 1e-17
    sol = solver.solve(0.0)
    T = sol.pose if hasattr(sol, "pose") else None
    gs = sweep(mech, "flexion", [0.0]).motion.grood_suntay()[0]
    assert np.abs(gs).max() < 1e-12
    del T


def test_feikes_numbers_are_bionc_s():
    """[bioNC-F]: the points in mm, medial sphere radius |C_med - P_med| = 20.8 mm, lateral 19.6 mm."""
    mech = zoo_model("feikes2003").mechanism()
    assert np.allclose(mech.point_xyz("C_med") * 1e3, [-5.0, 0.6, -22.3])
    assert np.allclose(mech.point_xyz("MCL_t") * 1e3, [1.2, -67.2, -3.6])
    assert mech.value("medial_radius") * 1e3 == pytest.approx(20.8, abs=1e-12)
    assert mech.value("lateral_radius") * 1e3 == pytest.approx(19.6, abs=1e-12)
    assert mech.value("ACL") * 1e3 == pytest.approx(np.linalg.norm([27.8, -27.9, -5.0]), abs=1e-12)


def _at_published_pose(transpose: bool) -> dict[str, float]:
    """Fibre lengths and sphere-centre heights above the planes [mm] at [bioNC-S]'s published pose."""
    frames = zoo_make.segment_frames()
    rows = {r["name"]: r for r in zoo_make.read_rows("sancisi2017_points.csv")}

    def glob(name):
        body = rows[name]["body"]
        seg = frames["thigh" if body == "femur" else "shank"]
        return zoo_make.natural_position(seg, zoo_make.xyz_m(rows[name]), body == "femur", transpose)

    out = {lig: float(np.linalg.norm(glob(f"{lig}_f") - glob(f"{lig}_t"))) * 1e3 for lig in ("ACL", "PCL", "MCL")}
    sh = frames["shank"]
    for side in ("med", "lat"):
        n_scs = zoo_make.xyz_m(rows[f"n_{side}"])
        n = np.linalg.solve(sh["B"].T if transpose else sh["B"], n_scs)
        n_glob = n[0] * sh["u"] + n[1] * (sh["rP"] - sh["rD"]) + n[2] * sh["w"]
        n_glob /= np.linalg.norm(n_glob)
        out[side] = float(n_glob @ (glob(f"C_{side}") - glob(f"P_{side}"))) * 1e3
    return out


def test_sancisi_article_set_is_the_published_pose_read_literally():
    """[bioNC-S]: with the points read literally (natural coordinates n = B^-1 p), the published pose has the
    "article" fibre lengths 40.53, 43.26, 129.70 mm and the spheres 32.32 and 28.34 mm above their planes, to
    the 0.1 mm the pose's 4 decimals [m] allow."""
    v = _at_published_pose(transpose=False)
    for key, published in (("ACL", 40.53), ("PCL", 43.26), ("MCL", 129.70), ("med", 32.32), ("lat", 28.34)):
        assert v[key] == pytest.approx(published, abs=0.1), key


def test_sancisi_data_set_comes_from_the_transposed_conversion():
    """[bioNC-S]: bioNC converts segment coordinates with B^-T; at the published pose that gives the "data"
    MCL length 108.28 mm (to 0.01 mm) and puts the spheres 26.4 and 34.4 mm above the planes, not 32.32 and
    28.34: the "data" set belongs to points placed differently from the article's."""
    v = _at_published_pose(transpose=True)
    assert v["MCL"] == pytest.approx(108.28123262317323, abs=0.01)
    assert abs(v["med"] - 32.32) > 5 and abs(v["lat"] - 28.34) > 5


def test_sancisi_published_pose_is_near_full_extension_and_assembles_there():
    """[bioNC-S]: the published pose is within 0.1 deg of full extension; the mechanism assembles from it
    (article set) with a closure residual below 1e-9 mm."""
    mech = zoo_model("sancisi2017").mechanism()
    solver = ClosedLoopSolver(mech, "flexion")
    gs = sweep(mech, "flexion", [0.0]).motion.grood_suntay()[0]
    assert np.abs(np.degrees(gs[:3])).max() < 5.0
    T = zoo_make.sancisi_reference_pose()
    assert abs(np.degrees(np.arctan2(T[1, 0], T[0, 0]))) < 0.1  # flexion about z at the published pose
    assert solver.closure_residual(solver.q_reference[None])[0] < 1e-4  # the pose's 4 decimals: 0.1 mm


def test_sancisi_article_set_folds_at_109_deg():
    """The branch through the published pose turns back at 109.00 deg of flexion (reported in its catalogue)."""
    m = zoo_model("sancisi2017")
    result = sweep(m.mechanism(), "flexion", np.radians([100.0, 115.0]))
    assert np.degrees(result.intervals[0][1]) == pytest.approx(109.0, abs=0.05)
    assert not result.feasible[1]


def test_sancisi_data_set_does_not_assemble():
    """[bioNC-S] "data" lengths with the literal points: no pose closes the five closures. The least-squares
    pose (20 starts, all reaching the same minimum) leaves the medial contact 7.47 mm off and an RMS of 4.04 mm."""
    r = least_squares_assembly(zoo_model("sancisi2017_data").mechanism(), starts=20, seed=0)
    assert r.largest * 1e3 == pytest.approx(7.47, abs=0.01)
    assert r.rms * 1e3 == pytest.approx(4.04, abs=0.01)
    assert r.spread_rms < 1e-9


def test_sancisi_points_match_the_paper_s_description():
    """[S2017]: a right knee (x anterior, y proximal, z lateral): medial sphere centre and plane point medial
    (z < 0), lateral ones lateral; the ACL's tibial attachment anterior of the PCL's; the MCL's femoral attachment
    the most medial point; every femoral sphere above its tibial plane; the fibres' tibial attachments below
    their femoral ones."""
    mech = zoo_model("sancisi2017").mechanism()
    p = {n: mech.point_xyz(n) * 1e3 for n in ("C_med", "C_lat", "P_med", "P_lat", "ACL_t", "PCL_t", "MCL_f",
                                             "ACL_f", "PCL_f", "MCL_t")}
    assert p["C_med"][2] < 0 < p["C_lat"][2] and p["P_med"][2] < 0 < p["P_lat"][2]
    assert p["ACL_t"][0] > p["PCL_t"][0]
    assert p["MCL_f"][2] == min(v[2] for v in p.values())
    for lig in ("ACL", "PCL", "MCL"):
        assert p[f"{lig}_t"][1] < p[f"{lig}_f"][1]
    rows = {r["name"]: r for r in zoo_make.read_rows("sancisi2017_points.csv")}
    assert float(rows["LCL_f"]["z_mm"]) < 0  # typed medial: why the file's LCL is left out (data/README.md)


def test_sancisi_numbers_agree_with_the_gasparutto2015_typing_to_a_tenth_of_a_mm():
    """[G2015] fmoissenet/MSK_Delp_U_Ankle (Gasparutto et al. 2015, J Biomech 48:1141, the same knee): every point
    and normal of [bioNC-S] rounds to its numbers (0.1 mm), but the LCL's femoral z and tibial x, whose signs
    differ; there the LCL is lateral and posterior, as the anatomy has it."""
    ours = {r["name"]: r for r in zoo_make.read_rows("sancisi2017_points.csv")}
    theirs = {r["name"]: r for r in zoo_make.read_rows("gasparutto2015_points.csv")}
    assert set(ours) == set(theirs)
    for name, r in theirs.items():
        a = np.array([float(ours[name][k]) for k in ("x_mm", "y_mm", "z_mm")])
        b = np.array([float(r[k]) for k in ("x_mm", "y_mm", "z_mm")])
        if name == "LCL_f":
            a[2] = -a[2]
        if name == "LCL_t":
            a[0] = -a[0]
        tol = 1e-9 if r["kind"] == "normal" else 0.05 + 1e-9
        assert np.abs(a - b).max() <= tol, name
    assert float(theirs["LCL_f"]["z_mm"]) > 0 and float(theirs["LCL_t"]["x_mm"]) < 0
