"""Damaged and adversarial inputs for ``kneeopt import-osim`` and ``kneeopt export``, through the CLI in-process.

Each case is refused (exit 1, one stderr line ``kneeopt CMD: error: ...`` naming the file and what was damaged,
no traceback, no output file and no temporary file left behind) or, where the damage leaves a valid input,
answered right (exit 0 and the undamaged input's answer). The damaged OpenSim models are made from
``tests/data/corpus_knee.osim`` (a CustomJoint knee of the project's own numbers), the mechanisms from
``tests/data/crossed_four_bar.urdf`` and the shipped files.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, assert_one_error_line

from kneeopt.cli import main
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import load_mechanism
from kneeopt.osim.write import mechanism_model

KNEE_OSIM = ROOT / "tests" / "data" / "corpus_knee.osim"
FOUR_BAR = ROOT / "tests" / "data" / "crossed_four_bar.urdf"
SPHERICAL = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"
K = KNEE_OSIM.read_text()
FB = FOUR_BAR.read_text()
OUT = "out.urdf"  # import-osim's output, in the case's folder
OSIM_OUT = "out.osim"  # export's output
X1 = "-2.0 -1.2 -0.5 -0.3 -0.1 0.1 0.25"  # translation1's knots
Y1 = "-0.003 0.0015 0.004 0.004 0.002 -0.001 -0.003"
PCL = '<closure name="PCL" type="distance" point1="PCL_f" point2="PCL_t" length="0.032557641192199416"/>'


def damaged(old: str, new: str, text: str = K) -> str:
    """``text`` with ``old`` (which it must hold) replaced by ``new``."""
    assert old in text, old
    return text.replace(old, new)


@dataclass
class Case:
    cid: str
    command: str
    argv: object  # (tmp) -> argv
    expect: tuple[str, ...] = ()  # substrings of the one error line
    ok: object = None  # (tmp, stdout) -> None: a valid input; check the answer


CASES: list[Case] = []


# ============================================================================ import-osim: damaged .osim files

OSIM_DAMAGE: dict[str, tuple[str | bytes, tuple[str, ...]]] = {
    "truncated": (K[: len(K) // 2], ("not an XML file",)),
    "empty": ("", ("not an XML file",)),
    "binary": (bytes(range(256)) * 4, ("not an XML file",)),
    "root_not_opensim": ('<?xml version="1.0"?><robot name="x"/>', ("<robot>", "not an OpenSim model")),
    "opensim3": (damaged('Version="40000"', 'Version="30000"'), ("Version='30000'", "OpenSim 4")),
    "no_model": ('<OpenSimDocument Version="40000"></OpenSimDocument>', ("no <Model>",)),
    "pin_joint": (damaged('<CustomJoint name="knee_r">', '<PinJoint name="knee_r">').replace("</CustomJoint>",
                                                                                              "</PinJoint>"),
                  ("<PinJoint name='knee_r'>", "only a CustomJoint is read")),
    "default_nan": (damaged("<default_value>0</default_value>", "<default_value>nan</default_value>"),
                    ("<Coordinate name='knee_angle_r'>", "<default_value>nan</default_value> is not finite")),
    "default_inf": (damaged("<default_value>0</default_value>", "<default_value>inf</default_value>"),
                    ("<default_value>inf</default_value> is not finite",)),
    "range_inf": (damaged("<range>-2.0 0.2</range>", "<range>-inf 0.2</range>"), ("<range>-inf 0.2</range>",)),
    "range_reversed": (damaged("<range>-2.0 0.2</range>", "<range>0.2 -2.0</range>"),
                       ("<Coordinate name='knee_angle_r'>", "the lower end is above the upper")),
    "range_one_number": (damaged("<range>-2.0 0.2</range>", "<range>-2.0</range>"), ("<range> has 1 numbers",)),
    "knot_nan": (damaged(Y1, "nan" + Y1[6:]), ("<SimmSpline", "is not finite")),
    "knot_x_inf": (damaged(X1, X1[:-4] + "inf"), ("<SimmSpline", "<x>", "is not finite")),
    "knots_unsorted": (damaged(X1, "-2.0 -0.5 -1.2 -0.3 -0.1 0.1 0.25"), ("<SimmSpline", "strictly increasing")),
    "knots_repeated": (damaged(X1, "-2.0 -1.2 -1.2 -0.3 -0.1 0.1 0.25"), ("strictly increasing",)),
    "knots_y_short": (damaged(Y1, Y1[7:]), ("<x> has 7 knots and <y> 6",)),
    "one_knot": (damaged(f"<x>{X1}</x><y>{Y1}</y>", "<x>0</x><y>0.001</y>"), ("at least two knots",)),
    "knot_word": (damaged(Y1, "abc" + Y1[6:]), ("is not a list of numbers",)),
    "body_missing": (damaged("<socket_parent>/bodyset/tibia_r</socket_parent>",
                             "<socket_parent>/bodyset/shank_r</socket_parent>"),
                     ("'/bodyset/shank_r' is not a body of the model", "femur_r, tibia_r")),
    "frame_missing": (damaged("<socket_child_frame>tibia_offset", "<socket_child_frame>shank_offset"),
                      ("'shank_offset' is neither a body nor a PhysicalOffsetFrame",)),
    "frame_cycle": (damaged("<socket_parent>/bodyset/tibia_r</socket_parent>",
                            "<socket_parent>tibia_offset</socket_parent>"),
                    ("<PhysicalOffsetFrame name='tibia_offset'>", "a cycle")),
    "same_body": (damaged("<socket_parent>/bodyset/tibia_r</socket_parent>",
                          "<socket_parent>/bodyset/femur_r</socket_parent>"), ("joins body 'femur_r' to itself",)),
    "duplicate_joint": (damaged('<WeldJoint name="ground_femur">',
                                '<CustomJoint name="knee_r"/>\n      <WeldJoint name="ground_femur">'),
                        ("joint 'knee_r' is defined twice",)),
    "duplicate_body": (damaged('<Body name="tibia_r"><mass>1</mass></Body>',
                               '<Body name="tibia_r"><mass>1</mass></Body>\n<Body name="tibia_r"/>'),
                       ("body 'tibia_r' is defined twice",)),
    "duplicate_coordinate": (damaged("</Coordinate>", '</Coordinate>\n<Coordinate name="knee_angle_r"><range>-1 1'
                                     "</range></Coordinate>"), ("coordinate 'knee_angle_r' is defined twice",)),
    "duplicate_axis": (damaged('<TransformAxis name="rotation3">', '<TransformAxis name="rotation2">'),
                       ("transform axis 'rotation2' is defined twice",)),
    "duplicate_offset_frame": (damaged('<PhysicalOffsetFrame name="tibia_offset">',
                                       '<PhysicalOffsetFrame name="tibia_offset"><socket_parent>/bodyset/tibia_r'
                                       '</socket_parent><translation>0 0.1 0</translation><orientation>0 0 0'
                                       '</orientation></PhysicalOffsetFrame>\n<PhysicalOffsetFrame name="tibia_offset">'),
                               ("offset frame 'tibia_offset' is defined twice",)),
    "body_named_ground": (damaged('<Body name="tibia_r"><mass>1</mass></Body>',
                                  '<Body name="tibia_r"><mass>1</mass></Body><Body name="ground"/>'),
                          ("a body named 'ground'",)),
    "axis_missing": (damaged('<TransformAxis name="rotation2">', '<TransformAxis name="rotationX">'),
                     ("missing <TransformAxis name='rotation2'>",)),
    "axis_zero": (damaged("<axis>0 1 0</axis><Constant", "<axis>0 0 0</axis><Constant"),
                  ("<TransformAxis name='rotation2'>", "must not be zero")),
    "axis_unknown_coordinate": (damaged('"translation1"><coordinates>knee_angle_r', '"translation1"><coordinates>hip_r'),
                                ("coordinate 'hip_r' is not a coordinate of the joint",)),
    "axis_two_coordinates": (damaged('"translation1"><coordinates>knee_angle_r',
                                     '"translation1"><coordinates>knee_angle_r knee_angle_r'), ("2 coordinates",)),
    "gcv_spline": (damaged("<SimmSpline name=\"function\"><x>" + X1, "<GCVSpline name=\"function\"><x>" + X1)
                   .replace(f"{Y1}</y></SimmSpline>", f"{Y1}</y></GCVSpline>"), ("<GCVSpline> is not supported",)),
    "two_functions": (damaged('<Constant name="function"><value>0</value></Constant></TransformAxis>',
                              '<Constant name="function"><value>0</value></Constant><Constant><value>1</value>'
                              '</Constant></TransformAxis>'), ("one function element",)),
    "dependent_rotations": (damaged('<axis>0 1 0</axis><Constant name="function"><value>0</value>',
                                    '<axis>0 0 1</axis><Constant name="function"><value>0.1</value>'),
                            ("rotation axes are not independent",)),
    "multiplier_without_function": (damaged('<LinearFunction name="function"><coefficients>1 0</coefficients>'
                                            '</LinearFunction>', '<MultiplierFunction name="function"><scale>2</scale>'
                                            '</MultiplierFunction>'), ("a MultiplierFunction needs one function",)),
    "multiplier_scale_nan": (damaged('<LinearFunction name="function"><coefficients>1 0</coefficients>'
                                     '</LinearFunction>', '<MultiplierFunction name="function"><function>'
                                     '<LinearFunction><coefficients>1 0</coefficients></LinearFunction></function>'
                                     '<scale>nan</scale></MultiplierFunction>'), ("<scale>nan</scale> is not finite",)),
    "polynomial_empty": (damaged('<Constant name="function"><value>0</value></Constant></TransformAxis>',
                                 '<PolynomialFunction name="function"><coefficients></coefficients>'
                                 '</PolynomialFunction></TransformAxis>'), ("at least one coefficient",)),
    "linear_one_coefficient": (damaged("<coefficients>1 0</coefficients>", "<coefficients>1</coefficients>"),
                               ("<coefficients> has 1 numbers; 2 expected",)),
    "orientation_two_numbers": (damaged("<translation>0 -0.4 0</translation><orientation>0 0 0</orientation>",
                                        "<translation>0 -0.4 0</translation><orientation>0 0</orientation>"),
                                ("<PhysicalOffsetFrame name='femur_offset'>", "<orientation> has 2 numbers")),
    "translation_nan": (damaged("<translation>0 -0.4 0</translation>", "<translation>0 nan 0</translation>"),
                        ("<translation>0 nan 0</translation> is not finite",)),
    "no_coordinates": (re.sub(r"<coordinates>\s*<Coordinate.*?</coordinates>", "<coordinates></coordinates>", K,
                              flags=re.S), ("'knee_angle_r' is not a coordinate of the joint",)),
    "coordinate_without_name": (damaged('<Coordinate name="knee_angle_r">', "<Coordinate>"),
                                ("a <Coordinate> without a name",)),
    "external_entity": (damaged('<?xml version="1.0" encoding="UTF-8" ?>',
                                '<?xml version="1.0" encoding="UTF-8" ?><!DOCTYPE x [<!ENTITY e SYSTEM '
                                '"file:///etc/hostname">]>').replace('<Model name="corpus_knee">',
                                                                     '<Model name="corpus_knee&e;">'),
                        ("not an XML file", "external entity")),
    "entity_expansion": ('<?xml version="1.0"?><!DOCTYPE l [<!ENTITY a "aaaaaaaaaa">'
                         + "".join(f'<!ENTITY {n} "{("&" + p + ";") * 10}">' for p, n in zip("abcdf", "bcdfg"))
                         + "]>" + K.split("-->", 1)[1].replace('<Model name="corpus_knee">', '<Model name="&g;">'),
                         ("not an XML file",)),
}


def _import_argv(content, joint=True):
    def build(tmp):
        p = tmp / "bad.osim"
        p.write_bytes(content) if isinstance(content, bytes) else p.write_text(content)
        return ["import-osim", str(p)] + (["--joint", "knee_r", "--out", str(tmp / OUT)] if joint else [])

    return build


for _name, (_content, _expect) in OSIM_DAMAGE.items():
    CASES.append(Case(f"import_{_name}", "import-osim", _import_argv(_content), ("bad.osim", *_expect)))

# the listing (without --joint) reads the file as far as the joints' names
for _name in ("truncated", "empty", "binary", "opensim3", "no_model", "external_entity"):
    CASES.append(Case(f"import_list_{_name}", "import-osim", _import_argv(OSIM_DAMAGE[_name][0], joint=False),
                      ("bad.osim", *OSIM_DAMAGE[_name][1])))
CASES.append(Case("import_list_joint_without_name", "import-osim",
                  _import_argv(damaged('<CustomJoint name="knee_r">', "<CustomJoint>"), joint=False),
                  ("bad.osim", "a <CustomJoint> without a name")))
CASES.append(Case("import_unknown_joint", "import-osim",
                  lambda tmp: ["import-osim", str(KNEE_OSIM), "--joint", "hip_r", "--out", str(tmp / OUT)],
                  ("corpus_knee.osim", "no joint 'hip_r'", "CustomJoints: knee_r")))
CASES.append(Case("import_missing_file", "import-osim",
                  lambda tmp: ["import-osim", str(tmp / "none.osim"), "--joint", "knee_r"], ("none.osim",)))


def _knee_motion(urdf: Path, driver: str) -> np.ndarray:
    return sweep(load_mechanism(urdf), driver, np.linspace(-1.9, 0.15, 6)).motion.poses


def _same_knee(driver="knee_angle_r"):
    """The import wrote the undamaged knee: the same motion at six knee angles (1e-12)."""
    def check(tmp, out):
        assert main(["import-osim", str(KNEE_OSIM), "--joint", "knee_r", "--out", str(tmp / "good.urdf")]) == 0
        np.testing.assert_allclose(_knee_motion(tmp / OUT, driver), _knee_motion(tmp / "good.urdf", "knee_angle_r"),
                                   rtol=0, atol=1e-12)
    return check


OSIM_HARMLESS = {
    "utf16": K.encode("utf-16"),
    "crlf_line_ends": K.replace("\n", "\r\n"),
    "default_outside_range": damaged("<default_value>0</default_value>", "<default_value>3</default_value>"),
    "comments_everywhere": K.replace("><", "><!-- a comment --><"),
    "unknown_elements": damaged("<clamped>true</clamped>", "<clamped>true</clamped><colour>red</colour>"),
}
for _name, _content in OSIM_HARMLESS.items():
    CASES.append(Case(f"import_harmless_{_name}", "import-osim", _import_argv(_content), ok=_same_knee()))
CASES.append(Case("import_harmless_quote_in_a_name", "import-osim",
                  _import_argv(damaged('<Coordinate name="knee_angle_r">', '<Coordinate name="knee&quot;r">')
                               .replace("<coordinates>knee_angle_r</coordinates>", '<coordinates>knee"r</coordinates>')),
                  ok=_same_knee('knee"r')))


def _lists_both(tmp, out):
    assert 'bad.osim: 2 CustomJoint(s): knee_r, knee_r' in out  # what the file holds; reading one is refused


CASES.append(Case("import_list_duplicate_joint", "import-osim",
                  _import_argv(OSIM_DAMAGE["duplicate_joint"][0].replace('<CustomJoint name="knee_r"/>',
                                                                         '<CustomJoint name="knee_r"></CustomJoint>'),
                               joint=False), ok=_lists_both))

# ============================================================================ export: mechanisms it cannot write


def _export_argv(content: str | None, *extra: str, exact: bool = True, mech: Path | None = None):
    def build(tmp):
        if content is not None:
            (tmp / "bad.urdf").write_text(content)
        path = tmp / "bad.urdf" if content is not None else mech
        return ["export", str(path), "--osim", str(tmp / OSIM_OUT), *(["--exact"] if exact else []), *extra]

    return build


NATURAL = damaged(PCL, '<closure name="tie" type="coupling" joint="acl_tibia" driver="acl_femur" '
                  'function="natural_cubic_spline" x="-1 0 1" y="0.5 0 0.3"/>', FB)
EXPORT_REFUSED = {
    "exact_sphere_plane": (_export_argv(None, mech=ROOT / "urdf" / "feikes2003.urdf"),
                           ("feikes2003.urdf", "closure 'medial' of kind 'sphere_plane' has no OpenSim constraint",
                            "without --exact")),
    "exact_natural_spline_coupling": (_export_argv(NATURAL), ("bad.urdf", "closure 'tie'", "natural cubic spline")),
    "exact_space_in_a_link_name": (_export_argv(damaged('"acl"', '"the acl"', FB)), ("link name 'the acl'",)),
    "exact_slash_in_a_link_name": (_export_argv(damaged('"acl"', '"a/cl"', FB)), ("link name 'a/cl'", "'/'")),
    "exact_link_named_ground": (_export_argv(damaged('"acl"', '"ground"', FB)), ("link name 'ground'",)),
    "exact_closure_named_as_a_coordinate": (_export_argv(damaged('name="PCL" type="distance"',
                                                                 'name="acl_femur" type="distance"', FB)),
                                            ("'acl_femur' would name both",)),
    "exact_truncated_mechanism": (_export_argv(FB[: len(FB) // 2]), ("bad.urdf", "not well-formed XML")),
    "exact_an_osim_file_as_mechanism": (lambda tmp: ["export", str(KNEE_OSIM), "--osim", str(tmp / OSIM_OUT),
                                                     "--exact"], ("corpus_knee.osim", "expected <robot>")),
    "spline_knots_past_the_fold": (_export_argv(None, "--start", "50", "--stop", "85", exact=False, mech=SPHERICAL),
                                   ("no pose at delta", "feasible interval(s): [48.513, 81.0141] deg")),
    "spline_three_knots": (_export_argv(None, "--start", "50", "--stop", "80", "--knots", "3", exact=False,
                                        mech=SPHERICAL), ("--knots must be at least 4",)),
    "spline_start_nan": (_export_argv(None, "--start", "nan", "--stop", "80", exact=False, mech=SPHERICAL),
                         ("--start",)),
    "spline_start_minus_inf": (_export_argv(None, "--start=-inf", "--stop", "80", exact=False, mech=SPHERICAL),
                               ("--start",)),
    "spline_stop_below_start": (_export_argv(None, "--start", "70", "--stop", "60", exact=False, mech=SPHERICAL),
                                ("--stop must be above --start",)),
    "spline_unknown_driver": (_export_argv(None, "--driver", "nope", "--start", "0", "--stop", "1", exact=False,
                                           mech=FOUR_BAR), ("unknown driver 'nope'", "acl_femur")),
    "spline_flexion_without_range": (_export_argv(None, exact=False, mech=FOUR_BAR),
                                     ("driver 'flexion' is not a joint with limits", "--start and --stop")),
}
for _name, (_build, _expect) in EXPORT_REFUSED.items():
    CASES.append(Case(f"export_{_name}", "export", _build, _expect))


def _exact_four_bar(tmp, out):
    assert "crossed_four_bar: the mechanism itself as an OpenSim model (2 joint(s), 1 constraint(s)" in out
    assert (tmp / OSIM_OUT).read_text() == mechanism_model(load_mechanism(FOUR_BAR))


def _exact_coupled(tmp, out):
    text = (tmp / OSIM_OUT).read_text()
    assert text.count("<CoordinateCouplerConstraint") == 2 and text.count("<SliderJoint") == 2
    assert text.count("<PinJoint") == 1


def _spline_back(tmp, out):
    """The spline export of the four-bar, imported again, moves as kneeopt's four-bar at the knots (1e-10: both
    sides are Newton solutions of their closures; measured 3.4e-12)."""
    assert main(["import-osim", str(tmp / OSIM_OUT), "--joint", "crossed_four_bar_joint", "--out",
                 str(tmp / "back.urdf")]) == 0
    knots = np.radians(np.linspace(-30, 30, 41))
    back = sweep(load_mechanism(tmp / "back.urdf"), "acl_femur", knots).motion.poses
    np.testing.assert_allclose(back, sweep(load_mechanism(FOUR_BAR), "acl_femur", knots).motion.poses, rtol=0,
                               atol=1e-10)


CASES += [Case("export_harmless_exact_four_bar", "export", _export_argv(None, mech=FOUR_BAR), ok=_exact_four_bar),
          Case("export_harmless_exact_coupled_knee", "export",
               _export_argv(None, mech=ROOT / "urdf" / "opensim_gait2392_knee.urdf"), ok=_exact_coupled),
          Case("export_harmless_spline_four_bar_and_back", "export",
               _export_argv(None, "--driver", "acl_femur", "--start", "-30", "--stop", "30", exact=False,
                            mech=FOUR_BAR), ok=_spline_back)]


# ============================================================================ the runner


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("c", CASES, ids=[c.cid for c in CASES])
def test_damaged_osim_input(c: Case, tmp_path, capsys):
    argv = c.argv(tmp_path)
    before = set(tmp_path.iterdir())
    code, out, err = _run(argv, capsys)
    assert "Traceback" not in err
    if c.ok is not None:
        assert code == 0, err
        c.ok(tmp_path, out)
        return
    assert_one_error_line(c.command, code, out, err, c.expect, warnings=False)
    assert set(tmp_path.iterdir()) == before, "a refused case left a file behind"


def test_corpus_size_and_spread():
    by_command = Counter(c.command for c in CASES)
    assert by_command["import-osim"] >= 40 and by_command["export"] >= 15
    assert sum(c.ok is None for c in CASES) >= 60
    assert len({c.cid for c in CASES}) == len(CASES)
