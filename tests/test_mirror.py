"""The mirror of a mechanism through its sagittal plane (kneeopt.model.mirror, ``kneeopt mirror``).

- Twice is identity: every knee of urdf/, data/ and tests/data/, mirrored twice (in memory, and through
  the files ``kneeopt mirror`` writes), has the file's numbers back (1e-12 m or rad).
- The mirror is a mirror: at mirrored configurations every named point and link frame of the mirror is
  the reflection of the original's (1e-12 m), every link frame right-handed; a solved pose of the original
  is a closed pose of the mirror.
- The anatomy (docs/conventions.md): a mirrored zoo knee swept along its driver gives the original's
  anatomical angles and translations (1e-9 deg and mm); the formula on the mirror's anatomical poses gives
  the original's alpha, px, py and beta, gamma, pz negated, exactly the signs the left-knee column of
  conventions.md flips.
- Jacobians: the mirror's closure Jacobians match finite differences on the manifold.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, fd_jacobian_on_manifold, random_configuration

from kneeopt.cli import main
from kneeopt.geometry import grood_suntay_from_poses
from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.kinematics.state import Kinematics
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import (
    MirrorWarning,
    load_mechanism,
    mechanism_for_side,
    mechanism_to_urdf,
    mirror_configuration,
    mirror_mechanism,
    parse_mechanism,
)
from kneeopt.model.kinds import CLOSURE_SPECS
from kneeopt.model.mirror import MIRRORED_CLOSURE_KINDS, link_reflections, parameter_signs
from kneeopt.zoo import catalogue

KNEES = sorted([*(ROOT / "urdf").glob("*.urdf"), *(ROOT / "data").glob("*.urdf"), *(ROOT / "tests" / "data").glob("*.urdf")])
TOL = 1e-12  # m, rad
DEG_TOL = 1e-9  # deg
MM_TOL = 1e-9  # mm

#: a knee with bone axes along no coordinate axis (the tibia's turned 30 deg about its link's y), a visual
#: box and an inertial, a floating and a prismatic joint, three closure kinds, a probe and a driver
TILTED = """<robot name="tilted">
  <link name="tibia"><visual><origin xyz="0.001 -0.2 0.003" rpy="0.1 0.2 0.3"/>
    <geometry><box size="0.1 0.2 0.3"/></geometry></visual>
    <inertial><origin xyz="0 -0.1 0.01" rpy="0 0 0"/><mass value="1"/>
    <inertia ixx="0.1" ixy="0.01" ixz="0.02" iyy="0.2" iyz="0.03" izz="0.3"/></inertial></link>
  <link name="femur"/><link name="pad"/>
  <joint name="free" type="floating"><parent link="tibia"/><child link="femur"/>
    <origin xyz="0.002 0.05 0.001" rpy="0.1 -0.2 0.05"/></joint>
  <joint name="slide" type="prismatic"><parent link="femur"/><child link="pad"/>
    <origin xyz="0 0.01 0.004" rpy="0 0.3 0.1"/><axis xyz="0 0.6 0.8"/><limit lower="-0.01" upper="0.02"/></joint>
  <kneeopt version="1" fixed="tibia" moving="femur" femur="femur" tibia="tibia" side="right">
    <bone link="tibia" anterior="0.8660254037844387 0 -0.5" proximal="y" lateral="0.5 0 0.8660254037844387"
          origin="0.001 0.002 0.003"/>
    <point name="C" link="femur" xyz="0.01 -0.02 0.03"/>
    <point name="P" link="tibia" xyz="0.004 0.002 -0.001"/>
    <point name="F" link="femur" xyz="0.01 0 0.005"/>
    <point name="T" link="tibia" xyz="0.01 -0.03 0.002"/>
    <point name="U" link="pad" xyz="-0.02 -0.01 0.01"/>
    <point name="V" link="tibia" xyz="0.02 -0.01 -0.01"/>
    <closure name="contact" type="sphere_plane" sphere="C" plane_point="P" radius="0.025" normal="0.1 1 0.2"/>
    <closure name="fibre" type="distance" point1="F" point2="T" length="0.06"/>
    <closure name="pair" type="coincident" point1="U" point2="V"/>
    <probe name="FT" point1="F" point2="T"/>
    <driver name="ang" type="angle" vertex="F" point1="C" point2="T"/>
  </kneeopt></robot>"""


def _load(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # files that name no bones say so; not what is tested here
        return load_mechanism(path)


def _numbers_differ(a, b) -> list[str]:
    """Where two mechanisms of the same structure differ by more than TOL (numbers) or at all (names)."""
    out = []
    for n, p in a.parameters.items():
        if abs(p.value - b.parameters[n].value) > TOL:
            out.append(f"parameter {n}: {p.value!r} != {b.parameters[n].value!r}")
    ja, jb = {j.name: j for j in a.joints}, {j.name: j for j in b.joints}
    assert ja.keys() == jb.keys()
    for n, j in ja.items():
        k = jb[n]
        assert (j.type, j.parent, j.child, j.pivot) == (k.type, k.parent, k.child, k.pivot)
        for lim in ("lower", "upper"):
            u, w = getattr(j, lim), getattr(k, lim)
            assert (u is None) == (w is None), (n, lim)
            if u is not None and abs(u - w) > TOL:
                out.append(f"joint {n} {lim}: {u!r} != {w!r}")
        if np.abs(np.subtract(j.axis, k.axis)).max() > TOL:
            out.append(f"joint {n} axis: {j.axis} != {k.axis}")
    for c, d in zip(a.closures, b.closures):
        assert (c.name, c.kind) == (d.name, d.kind)
        for (key, v), (key2, w) in zip(c.attrs, d.attrs):
            assert key == key2
            if isinstance(v, tuple):
                if np.abs(np.subtract(v, w)).max() > TOL:
                    out.append(f"closure {c.name} {key}: {v} != {w}")
            elif v != w:
                out.append(f"closure {c.name} {key}: {v} != {w}")
    an, bn = a.anatomy, b.anatomy
    assert (an.femur, an.tibia, an.side) == (bn.femur, bn.tibia, bn.side)
    for bone in ("femur", "tibia"):
        if np.abs(getattr(an, f"A_{bone}") - getattr(bn, f"A_{bone}")).max() > TOL:
            out.append(f"{bone} axes differ")
        if np.abs(getattr(an, f"o_{bone}") - getattr(bn, f"o_{bone}")).max() > TOL:
            out.append(f"{bone} origin differs")
    assert [p.name for p in a.points] == [p.name for p in b.points]
    assert a.probes == b.probes and a.drivers == b.drivers
    return out


def _cases():
    return {p.relative_to(ROOT).as_posix(): p for p in KNEES}


# --------------------------------------------------------------------------- twice is identity


@pytest.mark.parametrize("name", list(_cases()))
def test_mirroring_twice_gives_the_files_numbers(name, tmp_path):
    mech = _load(_cases()[name])
    once = mirror_mechanism(mech)
    assert once.anatomy.side != mech.anatomy.side
    assert _numbers_differ(mirror_mechanism(once), mech) == []
    # through the files the command writes (15 significant digits)
    a, b = tmp_path / "once.urdf", tmp_path / "twice.urdf"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["mirror", str(_cases()[name]), "--out", str(a)]) == 0
    assert main(["mirror", str(a), "--out", str(b)]) == 0
    assert load_mechanism(a).anatomy.side == once.anatomy.side
    assert _numbers_differ(load_mechanism(b), mech) == []


def test_tilted_bone_axes_visuals_and_inertia_twice():
    mech = parse_mechanism(TILTED, "tilted")
    once = parse_mechanism(mechanism_to_urdf(mirror_mechanism(mech)), "once")
    assert once.anatomy.side == "left"
    twice = parse_mechanism(mechanism_to_urdf(mirror_mechanism(once)), "twice")
    assert _numbers_differ(twice, mech) == []
    for lk, lk2 in zip(mech.links, twice.links):
        assert lk.visuals == lk2.visuals or lk.name == "tibia"
    import xml.etree.ElementTree as ET

    def numbers(xml):
        return [float(v) for el in ET.fromstring(xml).iter() for k, t in sorted(el.attrib.items())
                if k in ("xyz", "rpy", "ixx", "ixy", "ixz", "iyy", "iyz", "izz") for v in t.split()]

    tib, tib2 = (next(lk for lk in m.links if lk.name == "tibia").visuals[0] for m in (mech, twice))
    assert np.abs(np.subtract(numbers(tib), numbers(tib2))).max() < TOL


@pytest.mark.parametrize("name", [*list(_cases()), "tilted"])
def test_parameter_signs_say_what_the_mirror_does(name):
    mech = parse_mechanism(TILTED, "tilted") if name == "tilted" else _load(_cases()[name])
    mirrored = mirror_mechanism(mech)
    signs = parameter_signs(mech)
    assert signs.keys() == mech.parameters.keys()
    for n, s in signs.items():
        if s is not None:
            assert mirrored.value(n) == s * mech.value(n) + 0.0, n
    if name == "tilted":  # the tibia's reflection mixes its points' coordinates
        assert signs["p_x"] is None and signs["c_x"] == 1.0
    else:  # every point of the shipped knees is on a link whose mirror negates one coordinate
        assert all(signs[n] is not None for p in mech.points for n in p.params)


def test_every_closure_kind_has_a_mirror_rule():
    assert set(CLOSURE_SPECS) == set(MIRRORED_CLOSURE_KINDS), "a closure kind without a mirror rule"


# --------------------------------------------------------------------------- the mirror is a mirror


def _world_frames(mech, q):
    kin = Kinematics(mech).update(q, jacobians=False)
    names = [lk.name for lk in mech.links] + [p.name for p in mech.points]
    return {n: kin.placement(n) for n in names}


@pytest.mark.parametrize("name", [*list(_cases()), "tilted"])
def test_points_and_frames_are_reflected(name, rng):
    mech = parse_mechanism(TILTED, "tilted") if name == "tilted" else _load(_cases()[name])
    mirrored = mirror_mechanism(mech)
    S = link_reflections(mech)
    M = S[mech.root_link]  # the reflection of the world (the root link's frame)
    for _ in range(3):
        q = random_configuration(mech.model, rng)
        qm = mirror_configuration(mech, q)
        a, b = _world_frames(mech, q), _world_frames(mirrored, qm)
        for n, T in a.items():
            link = n if n in S else mech.point(n).link
            Tm = b[n]
            assert np.abs(Tm[:3, 3] - M @ T[:3, 3]).max() < TOL, n
            assert np.abs(Tm[:3, :3] - M @ T[:3, :3] @ S[link]).max() < TOL, n
            assert np.linalg.det(Tm[:3, :3]) == pytest.approx(1.0, abs=1e-12), n


def test_tilted_visual_and_inertia_are_reflected():
    import xml.etree.ElementTree as ET

    from kneeopt.geometry import matrix_from_rpy

    mech = parse_mechanism(TILTED, "tilted")
    S = link_reflections(mech)["tibia"]
    el = ET.fromstring(next(lk for lk in mirror_mechanism(mech).links if lk.name == "tibia").visuals[0])
    o = el.find("visual/origin")
    xyz = np.array([float(v) for v in o.get("xyz").split()])
    R = matrix_from_rpy([float(v) for v in o.get("rpy").split()])
    assert np.abs(xyz - S @ np.array([0.001, -0.2, 0.003])).max() < TOL
    assert np.abs(R - S @ matrix_from_rpy([0.1, 0.2, 0.3]) @ S).max() < TOL
    inertia = el.find("inertial/inertia")
    keys = (("ixx", "ixy", "ixz"), ("ixy", "iyy", "iyz"), ("ixz", "iyz", "izz"))
    Im = np.array([[float(inertia.get(k)) for k in row] for row in keys])
    inertia_matrix = np.array([[0.1, 0.01, 0.02], [0.01, 0.2, 0.03], [0.02, 0.03, 0.3]])
    assert np.abs(Im - S @ inertia_matrix @ S).max() < TOL


def test_mesh_of_an_axis_aligned_link_is_scaled_and_of_a_tilted_one_refused():
    from kneeopt.errors import ModelError

    meshed = TILTED.replace('<box size="0.1 0.2 0.3"/>', '<mesh filename="tibia.stl" scale="1 1 1"/>')
    aligned = meshed.replace('anterior="0.8660254037844387 0 -0.5" proximal="y" lateral="0.5 0 0.8660254037844387"',
                             'anterior="x" proximal="y" lateral="z"')
    m = mirror_mechanism(parse_mechanism(aligned, "aligned"))
    assert 'scale="1 1 -1"' in next(lk for lk in m.links if lk.name == "tibia").visuals[0]
    with pytest.raises(ModelError, match="link 'tibia': a mesh cannot be mirrored"):
        mirror_mechanism(parse_mechanism(meshed, "tilted"))


@pytest.mark.parametrize("name", [n for n in _cases() if "crossed" in n or "rrpp" in n or "spherical" in n
                                  or "two_contact" in n or "feikes" in n])
def test_a_solved_pose_mirrors_to_a_closed_pose_and_jacobians_match_fd(name, rng):
    mech = _load(_cases()[name])
    mirrored = mirror_mechanism(mech)
    msolver = ClosedLoopSolver(mirrored)
    driver, values = ("delta", [55.0, 65.0]) if "spherical" in name else ("flexion", [10.0, 40.0])
    r = sweep(mech, driver, np.radians(values))
    assert r.feasible.all() and r.residual.max() < 1e-12
    Qm = np.array([mirror_configuration(mech, q) for q in r.q])
    assert msolver.closure_residual(Qm).max() < 1e-12
    np.testing.assert_allclose(ClosedLoopSolver(mirrored, driver).driver_values(Qm), np.radians(values), atol=1e-12)
    for _ in range(2):
        qr = random_configuration(mirrored.model, rng)
        _, J = msolver.evaluate(qr[None], jacobian=True)
        J_fd = fd_jacobian_on_manifold(lambda x: msolver.evaluate(x[None], jacobian=False)[0][0, :msolver.m],
                                       mirrored.model, qr)
        assert np.abs(J[0, :msolver.m] - J_fd).max() < 1e-6 * max(1.0, np.abs(J_fd).max())


# --------------------------------------------------------------------------- the anatomy of each side


def _zoo_sweeps():
    return [m for m in catalogue().values() if m.assembles]


@pytest.mark.parametrize("model", _zoo_sweeps(), ids=lambda m: m.name)
def test_mirrored_zoo_knee_swept_gives_the_originals_anatomical_values(model):
    mech = model.mechanism()
    mirrored = mirror_mechanism(mech)
    lo, hi = model.driver_range_deg
    values = np.radians(np.linspace(lo, hi, 41))
    r, rm = sweep(mech, model.driver, values), sweep(mirrored, model.driver, values)
    assert r.feasible.all() and rm.feasible.all()
    assert rm.residual.max() < 1e-11
    g, gm = r.motion.grood_suntay(), rm.motion.grood_suntay()
    assert np.abs(np.degrees(g[:, :3] - gm[:, :3])).max() < DEG_TOL
    assert np.abs(1e3 * (g[:, 3:] - gm[:, 3:])).max() < MM_TOL
    # conventions.md: on the other side the formula's beta, gamma and pz change sign, alpha, px, py do not
    an, anm = mech.anatomy, mirrored.anatomy
    raw = grood_suntay_from_poses(an.anatomical_poses(r.motion.poses, mech.fixed_link, mech.moving_link))
    raw_m = grood_suntay_from_poses(anm.anatomical_poses(rm.motion.poses, mirrored.fixed_link, mirrored.moving_link))
    signs = np.array([1.0, -1.0, -1.0, 1.0, 1.0, -1.0])
    scale = np.array([180 / np.pi] * 3 + [1e3] * 3)
    assert np.abs((raw_m - signs * raw) * scale).max() < 1e-9
    if model.name in ("feikes2003", "sancisi2017", "opensim_rajagopal2016"):  # not planar: the signs are seen
        assert np.abs(raw[:, [1, 2, 5]] * scale[[1, 2, 5]]).max() > 1.0


def test_mechanism_for_side_mirrors_with_one_warning_or_keeps():
    mech = _load(ROOT / "urdf" / "arredondo2019_rrpp_4sps.urdf")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        same = mechanism_for_side(mech, "left", "the workspace")
        other = mechanism_for_side(mech, "right", "the workspace")
    assert same is mech and other.anatomy.side == "right"
    mirrored = [w for w in caught if issubclass(w.category, MirrorWarning)]
    assert len(mirrored) == 1
    assert "a left knee, and the workspace is a right knee: using the mechanism's mirror" in str(mirrored[0].message)


# --------------------------------------------------------------------------- problems and the leg use the mirror


def test_the_leg_of_the_other_side_gets_the_knees_mirror():
    """The markers kind's knee on a leg of the other side: mirrored (one warning line), and the calibration
    that refuses a knee of the other side then takes it."""
    from types import SimpleNamespace

    from kneeopt.errors import DataError
    from kneeopt.kinds.markers.calibrate import calibrate
    from kneeopt.kinds.markers.kind import load_knee
    from kneeopt.kinds.markers.synthetic import synthetic_marker_set, synthetic_static

    rrpp = ROOT / "urdf" / "arredondo2019_rrpp_4sps.urdf"
    spec = SimpleNamespace(knee=rrpp, marker_set=SimpleNamespace(side="right", source="right.toml"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        text, knee = load_knee(spec)
    assert [str(w.message) for w in caught if issubclass(w.category, MirrorWarning)] == [
        f"{rrpp}: a left knee, and the leg of right.toml is a right knee: using the mechanism's mirror through its "
        "sagittal plane (a right knee; `kneeopt mirror` writes it)"]
    assert knee.anatomy.side == "right" and parse_mechanism(text, "again").anatomy.side == "right"
    ms, static = synthetic_marker_set("right"), synthetic_static(side="right")
    with pytest.raises(DataError, match="is a left knee, but the leg"):
        calibrate(static, ms, _load(rrpp))
    cal = calibrate(static, ms, knee)
    assert np.isfinite(cal.static_knee).all()
    # a knee of the leg's side is kept as it is
    spec_left = SimpleNamespace(knee=rrpp, marker_set=SimpleNamespace(side="left", source="left.toml"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", MirrorWarning)
        text_left, knee_left = load_knee(spec_left)
    assert text_left == rrpp.read_text() and knee_left.anatomy.side == "left"


def _knee4dof_problem(tmp_path, side_line: str, fixed="femur_distal_r", moving="tibia_proximal_r") -> Path:
    text = (ROOT / "problems" / "arredondo2019_mri.toml").read_text().replace('"../urdf/', f'"{ROOT}/urdf/')
    text = text.replace('side = "right"\n', side_line)
    text = text.replace('fixed_body = "femur_distal_r"', f'fixed_body = "{fixed}"')
    text = text.replace('moving_body = "tibia_proximal_r"', f'moving_body = "{moving}"')
    text = text.replace('file = "shared:', 'file = "/nonexistent/shared/')  # loaded only, not run
    p = tmp_path / "problem.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("side_line, fixed, want, mirrored", [
    ('side = "right"\n', "femur_distal_r", "right", True),
    ('side = "left"\n', "femur_distal_r", "left", False),
    ("", "femur_distal_r", "right", True),  # the bodies' _r
    ("", "femur_distal", "left", None),  # unknown: the mechanism's, said so
])
def test_knee4dof_problem_uses_the_mirror_for_a_workspace_of_the_other_side(tmp_path, side_line, fixed, want, mirrored):
    from kneeopt.kinds.knee4dof.model import insertions_of
    from kneeopt.kinds.registry import load_problem

    path = _knee4dof_problem(tmp_path, side_line, fixed, "tibia_proximal" if fixed == "femur_distal" else "tibia_proximal_r")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            spec = load_problem(path).spec
        except Exception as exc:  # the workspace file is read at run time only
            pytest.fail(f"the problem did not load: {exc}")
    lines = [str(w.message) for w in caught if issubclass(w.category, MirrorWarning)]
    assert len(lines) == (0 if mirrored is False else 1), lines
    assert spec.mechanism.anatomy.side == want
    start = insertions_of(_load(ROOT / "urdf" / "arredondo2019_rrpp_4sps.urdf"))
    z = insertions_of(spec.mechanism).femur["LCL"][2]
    if mirrored:
        assert "using the mechanism's mirror" in lines[0] and z == -start.femur["LCL"][2]
    else:
        assert z == start.femur["LCL"][2]
    if mirrored is None:
        assert "the workspace does not say which knee it is: taken to be the mechanism's (left)" in lines[0]


def test_estimation_problem_mirrors_for_a_reference_of_the_other_side(tmp_path):
    """A right knee's problem given a left knee's reference motion: the mechanism is mirrored, the bounds and the
    compared set with it."""
    from kneeopt.kinds.registry import load_problem

    src = (ROOT / "problems" / "ciszkiewicz2014_estimate20.toml").read_text().replace('"../', f'"{ROOT}/')
    ref = (ROOT / "data" / "ciszkiewicz2014_reference20.csv").read_text()
    assert "# femur=" not in ref  # an older motion: anatomical values with no side
    right = load_problem(_write(tmp_path / "right.toml", src)).spec
    from kneeopt import Motion
    from kneeopt.geometry import Anatomy

    older = Motion.from_csv(ROOT / "data" / "ciszkiewicz2014_reference20.csv")
    gs = older.grood_suntay()
    left = Motion.from_grood_suntay(gs[:, :3], gs[:, 3:], fixed_frame="tibia", moving_frame="femur",
                                    anatomy=Anatomy("femur", "tibia", "left"), driver=older.driver,
                                    driver_name=older.driver_name, driver_unit=older.driver_unit)
    left.to_csv(tmp_path / "left.csv")
    left_ref = (tmp_path / "left.csv").read_text()
    assert "# side=left" in left_ref
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mirrored = load_problem(_write(tmp_path / "left.toml", src.replace(
            f'"{ROOT}/data/ciszkiewicz2014_reference20.csv"', f'"{_write(tmp_path / "left.csv", left_ref)}"'))).spec
    assert [w for w in caught if issubclass(w.category, MirrorWarning)]
    assert right.mechanism.anatomy.side == "right" and mirrored.mechanism.anatomy.side == "left"
    for fa, fb in zip(right.free, mirrored.free):
        va, vb = right.mechanism.value(fa.name), mirrored.mechanism.value(fb.name)
        if fa.name.endswith("_z"):
            assert vb == -va and (fb.lower, fb.upper) == pytest.approx((-fa.upper, -fa.lower), abs=1e-15)
        else:
            assert vb == va and (fb.lower, fb.upper) == pytest.approx((fa.lower, fa.upper), abs=1e-15)
    for n, v in right.compare.items():
        assert mirrored.compare[n] == (-v if n.endswith("_z") else v)


def _write(p: Path, text: str) -> str:
    p.write_text(text)
    return str(p)
