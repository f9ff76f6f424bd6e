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
