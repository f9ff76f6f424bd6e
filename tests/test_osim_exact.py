"""``kneeopt export --exact``: the mechanism itself in OpenSim 4.6: revolute joints as PinJoints, prismatic
ones as SliderJoints, spherical as BallJoints, floating as FreeJoints, chains of them with every link a
body, distance closures as ConstantDistanceConstraints and couplings as CoordinateCouplerConstraints.

Checked in OpenSim (a process of its own, ``osim_support.py``; skipped with a reason without it, a failure
with KNEEOPT_REQUIRE_OPENSIM=1): set to kneeopt's configuration, every body is where kneeopt puts it; with the
driver's coordinate locked and the others started off, OpenSim's assembly lands on kneeopt's pose (1e-6 mm).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import ROOT
from osim_support import opensim_call, require_opensim

from kneeopt.errors import ModelError
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import load_mechanism, parse_mechanism
from kneeopt.osim.write import exact_coordinate_names, exact_coordinates, mechanism_model
from kneeopt.paths import project_urdf_file

FOUR_BAR = ROOT / "tests" / "data" / "crossed_four_bar.urdf"
TOL_M = 1e-9  # 1e-6 mm
FOUR_BAR_DEG = [-30.0, -20.0, -10.0, -2.5, 0.0, 2.5, 10.0, 20.0, 30.0]  # near extension, the reference's assembly

# a chain of every joint type, none aligned with a frame axis, origins turned and shifted, one pivot
CHAIN = """<robot name="chain">
  <link name="femur"/><link name="slider"/><link name="arm"/><link name="hand"/><link name="ball"/>
  <link name="free"/><link name="tibia"/>
  <joint name="slide" type="prismatic"><parent link="femur"/><child link="slider"/>
    <origin xyz="0.01 -0.02 0.03" rpy="0.1 -0.2 0.3"/><axis xyz="1 1 0.5"/>
    <limit lower="-0.05" upper="0.05" effort="0" velocity="0"/></joint>
  <joint name="turn" type="revolute"><parent link="slider"/><child link="arm"/>
    <origin xyz="0.02 0.01 -0.01" rpy="-0.4 0.25 1.1"/><axis xyz="0.3 -0.4 0.866"/>
    <limit lower="-2" upper="2" effort="0" velocity="0"/></joint>
  <joint name="spin" type="continuous"><parent link="arm"/><child link="hand"/>
    <pivot parent_point="H_arm" child_point="H_hand"/><axis xyz="0 0 -1"/></joint>
  <joint name="swivel" type="spherical"><parent link="hand"/><child link="ball"/>
    <origin xyz="0.005 0.006 -0.007" rpy="0.3 0.2 0.1"/></joint>
  <joint name="loose" type="floating"><parent link="ball"/><child link="free"/>
    <origin xyz="-0.01 0.0 0.02" rpy="0 0.5 0"/></joint>
  <joint name="weld" type="fixed"><parent link="free"/><child link="tibia"/>
    <origin xyz="0.0 -0.03 0.0" rpy="0.2 0 -0.1"/></joint>
  <kneeopt version="1" fixed="femur" moving="tibia" femur="femur" tibia="tibia" side="right">
    <point name="H_arm" link="arm" xyz="0.01 0.02 0.03"/><point name="H_hand" link="hand" xyz="-0.004 0.001 0.002"/>
    <point name="T1" link="tibia" xyz="0.012 -0.03 0.004"/><point name="A1" link="arm" xyz="-0.02 0.0 0.01"/>
  </kneeopt></robot>"""

# a slider-crank knee: the tibia slides along an axis of the femur and turns at the slider, a link of fixed
# length from the femur to the tibia closes the loop (1 DoF; the slide drives it)
SLIDER_CRANK = """<robot name="slider_crank">
  <link name="femur"/><link name="slider"/><link name="tibia"/>
  <joint name="slide" type="prismatic"><parent link="femur"/><child link="slider"/>
    <origin xyz="0 0 0" rpy="0 0 0.3"/><axis xyz="1 0.2 0"/>
    <limit lower="-0.02" upper="0.02" effort="0" velocity="0"/></joint>
  <joint name="hinge" type="revolute"><parent link="slider"/><child link="tibia"/>
    <pivot parent_point="S" child_point="S_t"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="0" velocity="0"/></joint>
  <kneeopt version="1" fixed="femur" moving="tibia" femur="femur" tibia="tibia" side="right">
    <point name="S" link="slider" xyz="0.01 -0.005 0"/><point name="S_t" link="tibia" xyz="0.01 -0.005 0"/>
    <point name="F" link="femur" xyz="-0.02 0.02 0"/><point name="P" link="tibia" xyz="-0.015 -0.03 0"/>
    <closure name="link" type="distance" point1="F" point2="P" length="0.05"/>
  </kneeopt></robot>"""


def _body_poses(mech, q) -> dict[str, np.ndarray]:
    """kneeopt's pose (4, 4) of every link in the root link's frame (OpenSim's ground) at ``q``."""
    pm = mech.pinocchio
    data = pm.model.createData()
    pin.framesForwardKinematics(pm.model, data, np.asarray(q, dtype=float))
    return {link.name: data.oMf[pm.frame_ids[link.name]].homogeneous.copy() for link in mech.links}


def _points(mech, link: str) -> list[np.ndarray]:
    return [np.zeros(3)] + [mech.point_xyz(p.name) for p in mech.points_on(link)]


def _worst_m(mech, want: dict[str, np.ndarray], got: dict[str, list]) -> float:
    """The largest distance [m] between a body's origin or named point placed by kneeopt and by OpenSim."""
    worst = 0.0
    for link, T in want.items():
        G = np.array(got[link])
        for p in _points(mech, link):
            worst = max(worst, float(np.linalg.norm((G[:3, :3] @ p + G[:3, 3]) - (T[:3, :3] @ p + T[:3, 3]))))
    return worst


def _write(mech, tmp_path, name: str):
    path = tmp_path / f"{name}.osim"
    path.write_text(mechanism_model(mech))
    return path


# --------------------------------------------------------------------------- without OpenSim


def test_the_exact_model_holds_every_joint_constraint_and_marker():
    text = mechanism_model(load_mechanism(FOUR_BAR))
    assert text.count("<PinJoint") == 2 and text.count("<ConstantDistanceConstraint") == 1
    assert text.count("<Marker ") == 6 and text.count("<Body ") == 3
    chain = parse_mechanism(CHAIN, "chain.urdf")
    text = mechanism_model(chain)
    for tag, n in (("SliderJoint", 1), ("PinJoint", 2), ("BallJoint", 1), ("FreeJoint", 1), ("WeldJoint", 2)):
        assert text.count(f"<{tag} ") == n, tag
    assert [n for j in chain.joints for n in exact_coordinate_names(j)] == [
        "slide", "turn", "spin", "swivel_rx", "swivel_ry", "swivel_rz", "loose_rx", "loose_ry", "loose_rz",
        "loose_tx", "loose_ty", "loose_tz"]
    # a limited joint's range is its limits, clamped; an unlimited one is not clamped
    assert '<Coordinate name="turn"><default_value>0</default_value><range>-2.0 2.0</range><clamped>true' in text
    assert '<Coordinate name="spin"><default_value>0</default_value><range>-3.141592653589793 3.141592653589793' \
           '</range><clamped>false' in text


def test_the_exact_model_refuses_what_opensim_has_no_part_for(tmp_path):
    feikes = load_mechanism(project_urdf_file("feikes2003.urdf"))
    with pytest.raises(ModelError, match=r"closure 'medial' of kind 'sphere_plane' has no OpenSim constraint"):
        mechanism_model(feikes)
    natural = SLIDER_CRANK.replace(
        '<closure name="link" type="distance" point1="F" point2="P" length="0.05"/>',
        '<closure name="tie" type="coupling" joint="hinge" driver="slide" function="natural_cubic_spline" '
        'x="-0.02 0 0.02" y="0.1 0 0.3"/>')
    with pytest.raises(ModelError, match=r"closure 'tie': a coupling by a natural cubic spline has no OpenSim"):
        mechanism_model(parse_mechanism(natural, "natural.urdf"))
    spaced = CHAIN.replace('"arm"', '"the arm"')
    with pytest.raises(ModelError, match=r"link name 'the arm' is no OpenSim component name \(holds ' '\)"):
        mechanism_model(parse_mechanism(spaced, "spaced.urdf"))
    clash = CHAIN.replace('name="turn"', 'name="swivel_rx"')
    with pytest.raises(ModelError, match=r"'swivel_rx' would name both the coordinate of joint 'swivel_rx' and the "
                                         r"coordinate of joint 'swivel'"):
        mechanism_model(parse_mechanism(clash, "clash.urdf"))


def test_export_exact_command_writes_the_four_bar(tmp_path, capsys):
    from kneeopt.cli import main

    out = tmp_path / "four_bar.osim"
    assert main(["export", str(FOUR_BAR), "--osim", str(out), "--exact"]) == 0
    assert "crossed_four_bar: the mechanism itself as an OpenSim model (2 joint(s), 1 constraint(s), 6 marker(s))" \
           in capsys.readouterr().out
    assert out.read_text() == mechanism_model(load_mechanism(FOUR_BAR))


# --------------------------------------------------------------------------- with OpenSim 4.6


def test_opensim_assembles_the_crossed_four_bar_to_kneeopt_poses(tmp_path):
    """At nine values of the ACL's angle from -30 to 30 deg (kneeopt's sweep from the reference: the crossed
    assembly), set to kneeopt's configuration, OpenSim places every body and marker where kneeopt does and its
    assembly leaves them there; with the ACL's angle locked and the tibia's joint started 0.1 rad off, OpenSim's
    assembly closes the PCL where kneeopt does: within 1e-6 mm, and the tibia's coordinate within 1e-9 rad."""
    require_opensim()
    mech = load_mechanism(FOUR_BAR)
    path = _write(mech, tmp_path, "four_bar")
    res = sweep(mech, "acl_femur", np.radians(FOUR_BAR_DEG))
    assert res.feasible.all() and res.residual.max() < 1e-13
    coords = [exact_coordinates(mech, q) for q in res.q]
    markers = [p.name for p in mech.points]
    out = opensim_call("assemble", path=str(path), coordinates=coords, fixed="femur", moving="tibia",
                       markers=markers)
    assert out["joints"] == {"ground_femur": "WeldJoint", "acl_femur": "PinJoint", "acl_tibia": "PinJoint"}
    assert (out["coordinates"], out["constraints"], out["bodies"], out["markers"]) == (2, 1, 3, 6)
    worst = {"set": 0.0, "assembled": 0.0, "locked": 0.0}
    for q, r in zip(res.q, out["results"]):
        assert r["error"] is None
        want = _body_poses(mech, q)
        for stage in ("set", "assembled"):
            worst[stage] = max(worst[stage], _worst_m(mech, want, r[stage]["bodies"]))
            for name in markers:
                T = want[mech.point(name).link]
                p = T[:3, :3] @ mech.point_xyz(name) + T[:3, 3]
                assert np.linalg.norm(np.array(r[stage]["markers"][name]) - p) < TOL_M, (stage, name)
    started_off = [{**c, "acl_tibia": c["acl_tibia"] + 0.1} for c in coords]
    locked = opensim_call("assemble_locked", path=str(path), coordinates=started_off, locked=["acl_femur"],
                          fixed="femur", moving="tibia")["results"]
    for q, c, r in zip(res.q, coords, locked):
        assert r["error"] is None
        assert r["coordinates"]["acl_femur"] == c["acl_femur"]  # locked: the driver as asked
        assert abs(r["coordinates"]["acl_tibia"] - c["acl_tibia"]) < 1e-9
        worst["locked"] = max(worst["locked"], _worst_m(mech, _body_poses(mech, q), r["assembled"]["bodies"]))
    print(f"crossed four-bar, ACL angle {FOUR_BAR_DEG[0]:g}..{FOUR_BAR_DEG[-1]:g} deg: OpenSim within "
          f"{worst['set'] * 1e3:.1e} mm (set), {worst['assembled'] * 1e3:.1e} mm (assembled), "
          f"{worst['locked'] * 1e3:.1e} mm (assembled from 0.1 rad off) of kneeopt's poses")
    assert max(worst.values()) < TOL_M


def test_opensim_places_a_chain_of_every_joint_type_as_kneeopt(tmp_path):
    """A chain of a slider, a pin, a pin about a pivot, a ball, a free joint and a weld, none along a frame
    axis, at 20 random configurations: every body within 1e-12 m of kneeopt's pose."""
    require_opensim()
    mech = parse_mechanism(CHAIN, "chain.urdf")
    path = _write(mech, tmp_path, "chain")
    rng = np.random.default_rng(7)
    model = mech.pinocchio.model
    qs = []
    for _ in range(20):
        q = pin.integrate(model, pin.neutral(model), 0.8 * rng.standard_normal(model.nv))
        q[mech.pinocchio.joints["slide"].idx_q] = rng.uniform(-0.05, 0.05)  # inside the clamped limits
        q[mech.pinocchio.joints["turn"].idx_q] = rng.uniform(-2, 2)
        qs.append(q)
    out = opensim_call("assemble", path=str(path), coordinates=[exact_coordinates(mech, q) for q in qs],
                       fixed="femur", moving="tibia")
    assert out["joints"] == {"ground_femur": "WeldJoint", "slide": "SliderJoint", "turn": "PinJoint",
                             "spin": "PinJoint", "swivel": "BallJoint", "loose": "FreeJoint", "weld": "WeldJoint"}
    worst = max(_worst_m(mech, _body_poses(mech, q), r["set"]["bodies"]) for q, r in zip(qs, out["results"]))
    print(f"chain of every joint type, 20 configurations: OpenSim within {worst:.1e} m of kneeopt")
    assert worst < 1e-12


def test_opensim_assembles_a_slider_crank_to_kneeopt_poses(tmp_path):
    """A prismatic joint in the loop: the slide locked at seven values across its limits, the hinge started
    0.1 rad off: OpenSim's assembly closes the link where kneeopt does (1e-6 mm)."""
    require_opensim()
    mech = parse_mechanism(SLIDER_CRANK, "slider_crank.urdf")
    path = _write(mech, tmp_path, "slider_crank")
    res = sweep(mech, "slide", np.linspace(-0.02, 0.02, 7))
    assert res.feasible.all() and res.residual.max() < 1e-13
    coords = [exact_coordinates(mech, q) for q in res.q]
    out = opensim_call("assemble_locked", path=str(path), locked=["slide"], fixed="femur", moving="tibia",
                       coordinates=[{**c, "hinge": c["hinge"] + 0.1} for c in coords])["results"]
    worst = 0.0
    for q, r in zip(res.q, out):
        assert r["error"] is None
        worst = max(worst, _worst_m(mech, _body_poses(mech, q), r["assembled"]["bodies"]))
    print(f"slider-crank, slide -20..20 mm: OpenSim's assembly within {worst * 1e3:.1e} mm of kneeopt's poses")
    assert worst < TOL_M


@pytest.mark.parametrize("fname", ["opensim_gait2392_knee.urdf", "opensim_rajagopal2016_knee.urdf",
                                   "opensim_rajagopal2023_knee.urdf"])
def test_opensim_assembles_the_coupled_knees_to_kneeopt_poses(fname, tmp_path):
    """OpenSim's own knees as kneeopt reads them (a joint per transform axis, couplings), written back exactly
    (SliderJoints, PinJoints, CoordinateCouplerConstraints): the knee angle locked at seven values over its
    range, every other coordinate started at 0: OpenSim's assembly places the tibia where kneeopt does."""
    require_opensim()
    mech = load_mechanism(project_urdf_file(fname))
    driver = next(j for j in mech.joints if j.lower is not None and j.upper is not None
                  and j.name not in {c.joint for c in mech.closures})
    path = _write(mech, tmp_path, "coupled")
    res = sweep(mech, driver.name, np.linspace(driver.lower, driver.upper, 7))
    assert res.feasible.all()
    out = opensim_call("assemble_locked", path=str(path), locked=[driver.name], fixed=mech.fixed_link,
                       moving=mech.moving_link,
                       coordinates=[{driver.name: exact_coordinates(mech, q)[driver.name]} for q in res.q])["results"]
    worst = 0.0
    for q, r in zip(res.q, out):
        assert r["error"] is None
        worst = max(worst, _worst_m(mech, _body_poses(mech, q), r["assembled"]["bodies"]))
    print(f"{fname}: {driver.name} over its range, OpenSim's assembly within {worst * 1e3:.1e} mm of kneeopt")
    assert worst < TOL_M
