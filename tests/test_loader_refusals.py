"""The loader's edge cases: each refusal triggered and named, and the defaults it fills in."""

from __future__ import annotations

import pytest

from kneeopt.errors import KneeoptError
from kneeopt.kinematics.drivers import make_driver
from kneeopt.model import parse_mechanism

# --------------------------------------------------------------------------- the loader's refusals


BASE = """<robot name="t">
  <link name="femur"/><link name="tibia"/>
  <joint name="knee" type="revolute"><parent link="femur"/><child link="tibia"/><axis xyz="0 0 2"/>{limit}</joint>
  <kneeopt fixed="femur" moving="tibia">
    <point name="A" link="femur" xyz="0.01 0 0"/><point name="B" link="tibia" xyz="0 0.02 0"/>
    <point name="C" link="tibia" xyz="0 0 0.03"/>
    {extra}
  </kneeopt></robot>"""


def doc(limit="", extra=""):
    return BASE.format(limit=limit, extra=extra)


@pytest.mark.parametrize("limit,extra,message", [
    ('<limit lower="0.5" upper="0.2"/>', "", "lower=0.5 is above upper=0.2"),
    ("", '<driver name="knee" vertex="A" point1="B" point2="C"/>', "name 'knee' is already used"),
    ("", '<probe name="p" point1="A" point2="B"/><driver name="p" vertex="A" point1="B" point2="C"/>',
     "name 'p' is already used"),
    ("", '<closure name="c" type="distance" point1="A" point2="B" length="0.02"/>'
         '<driver name="c" vertex="A" point1="B" point2="C"/>', "name 'c' is already used"),
    ("", '<closure name="c" type="distance" point1="A" point2="B" length="0.02"/>'
         '<probe name="c" point1="A" point2="B"/>', "name 'c' is already used"),
    ("", '<closure name="c" type="distance" point1="A" point2="B" length="0.02"/>'
         '<closure name="c" type="coincident" point1="A" point2="B"/>', "closure name 'c' is defined twice"),
    ("", '<closure name="c" type="distance" point1="A" point2="B" length="0"/>', "length=0.0 must be positive"),
    ("", '<closure name="c" type="distance" point1="A" point2="B" length="-0.01"/>', "must be positive"),
    ("", '<closure name="c" type="sphere_plane" sphere="A" plane_point="B" radius="0" normal="0 1 0"/>',
     "radius=0.0 must be positive"),
    ("", '<closure name="c" type="sphere_plane" sphere="A" plane_point="B" radius="0.01" normal="0 0 0"/>',
     "normal must not be zero"),
    ("", '<closure name="c" type="hinge" point1="A" point2="B"/>', "closure type 'hinge' is not supported"),
    ("", '<closure name="c" type="coincident" point1="A" point2="Z"/>', "point2='Z' is not a point"),
    ("", '<point name="A" link="tibia" xyz="0 0 0"/>', "point name 'A' is already used by a point"),
    ("", '<point name="tibia" link="tibia" xyz="0 0 0"/>', "point name 'tibia' is already used by a link"),
    ("", '<point name="D" link="fibula" xyz="0 0 0"/>', "link 'fibula' does not exist"),
    ("", '<driver name="d" type="distance" vertex="A" point1="B" point2="C"/>', "driver type 'distance'"),
    ("", "<ligament/>", "unknown element <ligament>"),
])
def test_loader_refuses(limit, extra, message):
    with pytest.raises(KneeoptError, match=message.replace("(", r"\(").replace("[", r"\[")):
        parse_mechanism(doc(limit, extra), "bad.urdf")


def test_loader_refuses_structure_errors():
    ok = doc()
    cases = {
        ok.replace('<joint name="knee" type="revolute">', '<joint name="knee" type="screw">'): "joint type 'screw'",
        ok.replace('<axis xyz="0 0 2"/>', '<axis xyz="0 0 0"/>'): "axis must not be zero",
        ok.replace('<child link="tibia"/>', '<child link="tibai"/>'): "child link 'tibai' does not exist",
        ok.replace('<link name="tibia"/>', '<link name="tibia"/><link name="tibia"/>'): "link 'tibia' is defined twice",
        ok.replace("</joint>", '</joint><joint name="knee" type="fixed"><parent link="femur"/><child link="tibia"/></joint>'):
            "joint 'knee' is defined twice",
        ok.replace('moving="tibia"', 'moving="femur"'): "fixed and moving links must differ",
        ok.replace('moving="tibia"', 'moving="patella"'): "moving link 'patella' does not exist",
        ok.replace("<robot", "<robt").replace("</robot>", "</robt>"): "expected <robot>",
        ok.replace("</kneeopt>", '</kneeopt><kneeopt/>'): "only one <kneeopt>",
    }
    for text, message in cases.items():
        with pytest.raises(KneeoptError, match=message):
            parse_mechanism(text, "bad.urdf")


def test_loader_keeps_limits_and_normalises_vectors():
    m = parse_mechanism(doc('<limit lower="-0.25" upper="1.5"/>',
                            '<closure name="s" type="sphere_plane" sphere="A" plane_point="B" radius="0.01" normal="0 3 4"/>'
                            '<closure name="l" type="distance" point1="A" point2="B" length="0.02"/>'
                            '<probe name="pb" point1="A" point2="C"/>'
                            '<driver name="d" vertex="A" point1="B" point2="C"/>'), "ok.urdf")
    j = m.joint("knee")
    assert (j.lower, j.upper) == (-0.25, 1.5) and j.axis == (0.0, 0.0, 1.0)
    assert make_driver(m, "knee").range == (-0.25, 1.5)
    s = m.closures[0]
    assert s.normal == pytest.approx((0.0, 0.6, 0.8)) and m.value(s.radius) == 0.01
    assert m.value(m.closures[1].length) == 0.02 and [c.kind for c in m.closures] == ["sphere_plane", "distance"]
    assert [p.name for p in m.probes] == ["pb"] and [d.name for d in m.drivers] == ["d"]
    assert m.point_xyz("B").tolist() == [0.0, 0.02, 0.0]
    one_sided = parse_mechanism(doc('<limit lower="-0.25"/>'), "ok.urdf").joint("knee")
    assert one_sided.lower == -0.25 and one_sided.upper is None
    equal = parse_mechanism(doc('<limit lower="0.3" upper="0.3"/>'), "ok.urdf").joint("knee")
    assert equal.lower == equal.upper == 0.3
    # the moving link defaults to the only other link
    no_kn = parse_mechanism(doc().split("<kneeopt")[0] + "</robot>", "ok.urdf")
    assert no_kn.fixed_link == "femur" and no_kn.moving_link == "tibia"


def test_loader_defaults_of_origin_and_axis():
    m = parse_mechanism(BASE.replace('<axis xyz="0 0 2"/>', '<origin rpy="0.1 0.2 0.3"/>').format(limit="", extra=""),
                        "ok.urdf")
    assert m.joint("knee").axis == (1.0, 0.0, 0.0)  # URDF's default axis
    assert [m.value(f"knee_origin_{k}") for k in ("x", "y", "z")] == [0.0, 0.0, 0.0]
    assert [m.value(f"knee_origin_{k}") for k in ("roll", "pitch", "yaw")] == [0.1, 0.2, 0.3]
    m = parse_mechanism(BASE.replace('<axis xyz="0 0 2"/>', '<origin xyz="0.01 0.02 0.03"/>').format(limit="", extra=""),
                        "ok.urdf")
    assert [m.value(f"knee_origin_{k}") for k in ("roll", "pitch", "yaw")] == [0.0, 0.0, 0.0]
    assert [m.value(f"knee_origin_{k}") for k in ("x", "y", "z")] == [0.01, 0.02, 0.03]


def test_loader_refuses_negative_radius_and_an_unnamed_moving_link():
    with pytest.raises(KneeoptError, match="radius=-0.01 must be positive"):
        parse_mechanism(doc(extra='<closure name="c" type="sphere_plane" sphere="A" plane_point="B" radius="-0.01" '
                                  'normal="0 1 0"/>'), "bad.urdf")
    three = doc().split("<kneeopt")[0].replace('<link name="tibia"/>', '<link name="tibia"/><link name="pad"/>')
    three = three.replace("</joint>", '</joint><joint name="s" type="fixed"><parent link="tibia"/><child link="pad"/></joint>')
    with pytest.raises(KneeoptError, match="say which link moves"):
        parse_mechanism(three + "</robot>", "bad.urdf")


TWO = """<robot name="t2">
  <link name="femur"/><link name="tibia"/><link name="pad"/>
  {joints}
  {kneeopt}
</robot>"""
J_KNEE = '<joint name="knee" type="revolute"><parent link="femur"/><child link="tibia"/><axis xyz="0 0 1"/></joint>'
J_PAD = '<joint name="pad_j" type="fixed"><parent link="tibia"/><child link="pad"/></joint>'


@pytest.mark.parametrize("joints,kneeopt,message", [
    ('<joint name="knee" type="revolute"><parent link="femur"/><axis xyz="0 0 1"/></joint>' + J_PAD, "",
     "a joint needs <parent link=...> and <child link=...>"),
    ('<joint name="knee" type="spherical"><parent link="femur"/><child link="tibia"/><axis xyz="0 0 1"/></joint>' + J_PAD,
     "", "a spherical joint has no axis"),
    (J_KNEE + '<joint name="pad_j" type="fixed"><parent link="femur"/><child link="tibia"/></joint>', "",
     "link 'tibia' is the child of two joints"),
    (J_KNEE, "", "roots found: femur, pad"),
    ('<joint name="a" type="fixed"><parent link="tibia"/><child link="femur"/></joint>'
     '<joint name="b" type="fixed"><parent link="femur"/><child link="tibia"/></joint>' + J_PAD, "",
     r"roots found: none \(a cycle\)"),
    ('<joint name="a" type="fixed"><parent link="tibia"/><child link="pad"/></joint>'
     '<joint name="b" type="fixed"><parent link="pad"/><child link="tibia"/></joint>', "", "the joints form a cycle"),
    ('<joint name="knee" type="spherical"><parent link="femur"/><child link="tibia"/><origin xyz="0.01 0 0"/>'
     '<pivot parent_point="A" child_point="B"/></joint>' + J_PAD,
     '<kneeopt moving="tibia"><point name="A" link="femur" xyz="0 0 0"/><point name="B" link="tibia" xyz="0 0 0"/></kneeopt>',
     "origin xyz must be zero"),
    ('<joint name="knee" type="spherical"><parent link="femur"/><child link="tibia"/>'
     '<pivot parent_point="A" child_point="Z"/></joint>' + J_PAD,
     '<kneeopt moving="tibia"><point name="A" link="femur" xyz="0 0 0"/></kneeopt>', "pivot child_point='Z' is not a point"),
    ('<joint name="knee" type="spherical"><parent link="femur"/><child link="tibia"/>'
     '<pivot parent_point="A" child_point="B"/></joint>' + J_PAD,
     '<kneeopt moving="tibia"><point name="A" link="femur" xyz="0 0 0"/><point name="B" link="pad" xyz="0 0 0"/></kneeopt>',
     "pivot child_point='B' is on link 'pad', expected 'tibia'"),
    ('<joint name="knee" type="spherical"><parent link="femur"/><child link="tibia"/>'
     '<pivot parent_point="A" child_point="B"/></joint>' + J_PAD, "", "pivot points need a <kneeopt> element"),
    (J_KNEE + J_PAD, '<kneeopt moving="tibia"><point name="A" link="femur" xyz="0 0 0" param="q"/>'
     '<point name="B" link="tibia" xyz="0 0 0" param="q"/></kneeopt>', "parameter name 'q_x' is defined twice"),
    (J_KNEE + J_PAD, '<kneeopt fixed="fibula" moving="tibia"/>', "fixed link 'fibula' does not exist"),
    (J_KNEE + J_PAD, '<kneeopt/>', "say which link moves"),
])
def test_loader_refuses_tree_and_pivot_errors(joints, kneeopt, message):
    with pytest.raises(KneeoptError, match=message):
        parse_mechanism(TWO.format(joints=joints, kneeopt=kneeopt), "bad.urdf")


def test_loader_refuses_a_file_without_links():
    with pytest.raises(KneeoptError, match="no <link> elements"):
        parse_mechanism('<robot name="empty"></robot>', "bad.urdf")


def test_loader_names_and_defaults():
    text = TWO.format(joints=J_KNEE.replace("</joint>", '<limit lower="-1" upper="1"/></joint>').replace(
        'type="revolute"', 'type="continuous"') + J_PAD, kneeopt=(
        '<kneeopt moving="pad"><!-- a comment is not an element -->'
        '<point name="A" link="femur" xyz="0.01 0 0"/><point name="B" link="pad" xyz="0 0.02 0" param="bb"/>'
        '<closure name="len" type="distance" point1="A" point2="B" length="0.03"/>'
        '<closure name="len2" type="distance" point1="A" point2="B" length="0.04" param="L2"/>'
        '<closure name="cs" type="sphere_plane" sphere="A" plane_point="B" radius="0.01" normal="0 1 0"/>'
        '<closure name="cs2" type="sphere_plane" sphere="A" plane_point="B" radius="0.02" normal="0 1 0" radius_param="r2"/>'
        '</kneeopt>'))
    m = parse_mechanism(text, "/some/dir/my_knee.urdf")
    assert m.name == "t2"  # the robot's name, not the file's
    assert m.fixed_link == "femur" and m.moving_link == "pad"  # fixed defaults to the tree's root
    j = m.joint("knee")
    assert j.type == "continuous" and j.lower is None and j.upper is None  # limits only for revolute and prismatic
    names = set(m.parameter_names)
    assert {"a_x", "a_y", "a_z", "bb_x", "bb_y", "bb_z", "len", "L2", "cs_radius", "r2"} <= names
    assert m.value("len") == 0.03 and m.value("L2") == 0.04 and m.value("cs_radius") == 0.01 and m.value("r2") == 0.02
    assert m.value("bb_y") == 0.02 and m.parameter("a_x").unit == "m" and m.parameter("knee_origin_roll").unit == "rad"
    assert [c.name for c in m.closures] == ["len", "len2", "cs", "cs2"]
