"""A corpus of damaged and adversarial inputs for ``zoo``, ``export``, ``import-osim`` and ``show``, and of output
paths that cannot be written, each run through the CLI in-process.

A case is either refused (exit 1, one stderr line ``kneeopt CMD: error: ...`` naming what the case damaged, no
traceback, and none of the case's output files on disk afterwards, nor a temporary file beside them) or, where
the damage leaves a valid input, answered correctly (exit 0, and the written file is checked).

The damaged ``.osim`` files are made from a shipped mechanism exported by ``kneeopt export``; the damaged run
folders from a solved synthetic 'markers' run. Unwritable places are ones that refuse root too: a folder under a
file, ``/proc`` and ``/sys``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_one_error_line

from kneeopt.cli import main
from kneeopt.paths import project_urdf_file

SPH_URDF = project_urdf_file("ciszkiewicz2014_spherical.urdf")
GAIT_URDF = project_urdf_file("opensim_gait2392_knee.urdf")
FEIKES = "feikes2003"
GAIT_JOINT = "opensim_gait2392_knee_joint"
#: places no one, root included, can create a file in
PROC = "/proc/kneeopt-no-such-folder"
SYS = "/sys/kneeopt-out"


@dataclass
class Case:
    cid: str
    command: str
    build: Callable[[Path, dict[str, Path]], list[str]]  # (tmp, shared inputs) -> argv
    expect: tuple[str, ...] = ()  # substrings of the error line
    absent: tuple[str, ...] = ()  # output paths (relative to tmp, or absolute) that must not exist afterwards
    ok: Callable[[Path, str], None] | None = None  # (tmp, stdout): a valid input; check the answer


CASES: list[Case] = []


def case(cid: str, command: str, *expect: str, absent: tuple[str, ...] = (), ok=None):
    def deco(fn):
        CASES.append(Case(cid, command, fn, tuple(expect), absent, ok))
        return fn

    return deco


def a_file(tmp: Path, name: str = "file.txt") -> Path:
    p = tmp / name
    p.write_text("a user's own file\n")
    return p


# ============================================================================ zoo NAME --write


def zoo_write(target: str) -> list[str]:
    return ["zoo", FEIKES, "--write", target]


case("zoo_write_under_a_file", "zoo", "file.txt is a file", absent=("file.txt/sub/k.urdf",))(
    lambda t, s: zoo_write(str(a_file(t) / "sub" / "k.urdf")))
case("zoo_write_directly_under_a_file", "zoo", "file.txt is a file, not a folder", absent=("file.txt/k.urdf",))(
    lambda t, s: zoo_write(str(a_file(t) / "k.urdf")))
case("zoo_write_proc", "zoo", "--write", "/proc is not writable", absent=(f"{PROC}/k.urdf",))(
    lambda t, s: zoo_write(f"{PROC}/k.urdf"))
case("zoo_write_sys", "zoo", f"--write {SYS}.urdf", "/sys is not writable", absent=(f"{SYS}.urdf",))(
    lambda t, s: zoo_write(f"{SYS}.urdf"))
case("zoo_write_a_folder", "zoo", "is a folder; give a file name")(
    lambda t, s: zoo_write(str(t)))
case("zoo_write_trailing_slash", "zoo", "names a folder", absent=("new",))(
    lambda t, s: zoo_write(str(t / "new") + "/"))
case("zoo_write_empty", "zoo", "--write is empty")(lambda t, s: zoo_write(""))
case("zoo_write_name_too_long", "zoo", "bytes", absent=())(
    lambda t, s: zoo_write(str(t / ("k" * 250 + ".urdf"))))
case("zoo_write_folder_name_too_long", "zoo", "more than the", absent=())(
    lambda t, s: zoo_write(str(t / ("d" * 300) / "k.urdf")))
case("zoo_write_a_pipe", "zoo", "not a regular file")(
    lambda t, s: (os.mkfifo(t / "pipe"), zoo_write(str(t / "pipe")))[1])
case("zoo_unknown_model_writes_nothing", "zoo", "no_such_knee", absent=("k.urdf",))(
    lambda t, s: ["zoo", "no_such_knee", "--write", str(t / "k.urdf")])
case("zoo_write_without_a_name", "zoo", "--write needs the NAME", absent=("k.urdf",))(
    lambda t, s: ["zoo", "--write", str(t / "k.urdf")])
case("zoo_out_without_compare", "zoo", "--out is for --compare", absent=("cmp",))(
    lambda t, s: ["zoo", FEIKES, "--out", str(t / "cmp")])
case("zoo_compare_out_under_a_file", "zoo", "file.txt is a file", absent=("file.txt/cmp",))(
    lambda t, s: ["zoo", "--compare", "--out", str(a_file(t) / "cmp")])
case("zoo_compare_out_proc", "zoo", "/proc is not writable", absent=(PROC,))(
    lambda t, s: ["zoo", "--compare", "--out", PROC])
case("zoo_compare_missing_walker", "zoo", "--walker", "not found", absent=("cmp",))(
    lambda t, s: ["zoo", "--compare", "--out", str(t / "cmp"), "--walker", str(t / "walker.csv")])
case("zoo_compare_walker_without_its_column", "zoo", "walker.csv", "no column 'flexion_deg'", absent=("cmp",))(
    lambda t, s: ["zoo", "--compare", "--out", str(t / "cmp"), "--walker", str(_walker_renamed(t))])
case("zoo_compare_truncated_mri", "zoo", "mri.sto", absent=("cmp",))(
    lambda t, s: ["zoo", "--compare", "--out", str(t / "cmp"), "--mri", str(_mri_truncated(t))])
case("zoo_compare_step_zero", "zoo", "--step must be positive", absent=("cmp",))(
    lambda t, s: ["zoo", "--compare", "--out", str(t / "cmp"), "--step", "0"])


def _walker_renamed(tmp: Path) -> Path:
    text = (_shared() / "walker1988" / "walker1988_polynomials_evaluated.csv").read_text()
    p = tmp / "walker.csv"
    p.write_text(text.replace("flexion_deg", "flexion", 1))
    return p


def _mri_truncated(tmp: Path) -> Path:
    text = (_shared() / "jam" / "dynamic_mri_passive_body_transformations.sto").read_text()
    p = tmp / "mri.sto"
    p.write_text(text[: text.index("endheader") + 200])
    return p


def _shared() -> Path:
    from conftest import shared_data_dir

    d = shared_data_dir()
    if not d.is_dir():
        pytest.skip(f"real data folder {d} not found (set KNEEOPT_SHARED_DATA)")
    return d


def _zoo_file_written(rel: str):
    def ok(tmp: Path, out: str) -> None:
        from kneeopt.zoo import zoo_model

        p = tmp / rel
        assert p.read_text() == zoo_model(FEIKES).urdf.read_text()
        assert f"wrote {p}" in out
        assert not list(p.parent.glob(".*.tmp")) and not list(p.parent.glob(".kneeopt-probe-*"))

    return ok


case("zoo_write_missing_parents_are_made", "zoo", ok=_zoo_file_written("a/b/c/k.urdf"))(
    lambda t, s: zoo_write(str(t / "a" / "b" / "c" / "k.urdf")))
case("zoo_write_replaces_a_file", "zoo", ok=_zoo_file_written("file.txt"))(
    lambda t, s: zoo_write(str(a_file(t))))


# ============================================================================ export --osim --figure


def export(t: Path, osim: str, *extra: str, mech: Path = SPH_URDF) -> list[str]:
    return ["export", str(mech), "--osim", osim, "--start", "50", "--stop", "80", "--knots", "5", *extra]


case("export_osim_under_a_file", "export", "--osim", "file.txt is a file", absent=("file.txt/k.osim",))(
    lambda t, s: export(t, str(a_file(t) / "k.osim")))
case("export_osim_proc", "export", "--osim", "/proc is not writable", absent=(f"{PROC}/k.osim",))(
    lambda t, s: export(t, f"{PROC}/k.osim"))
case("export_osim_a_folder", "export", "--osim", "is a folder")(lambda t, s: export(t, str(t)))
case("export_figure_under_a_file_writes_no_osim", "export", "--figure", "file.txt is a file",
     absent=("k.osim", "file.txt/k.png"))(
    lambda t, s: export(t, str(t / "k.osim"), "--figure", str(a_file(t) / "k.png")))
case("export_figure_sys_writes_no_osim", "export", "--figure", "/sys is not writable", absent=("k.osim", f"{SYS}.png"))(
    lambda t, s: export(t, str(t / "k.osim"), "--figure", f"{SYS}.png"))
case("export_figure_unknown_format_writes_no_osim", "export", "--figure", "'.xyz' is not a format",
     absent=("k.osim", "k.xyz"))(
    lambda t, s: export(t, str(t / "k.osim"), "--figure", str(t / "k.xyz")))
case("export_figure_is_the_osim", "export", "--figure", "is also the --osim file", absent=("k.png",))(
    lambda t, s: export(t, str(t / "k.png"), "--figure", str(t / "k.png")))
case("export_figure_a_folder_writes_no_osim", "export", "--figure", "is a folder", absent=("k.osim",))(
    lambda t, s: export(t, str(t / "k.osim"), "--figure", str(t)))
case("export_osim_is_the_mechanism", "export", "--osim", "is also the input mechanism file")(
    lambda t, s: export(t, str(s["sph_copy"]), mech=s["sph_copy"]))
case("export_exact_with_figure", "export", "--figure", "--exact writes no splines", absent=("k.osim", "k.png"))(
    lambda t, s: ["export", str(SPH_URDF), "--osim", str(t / "k.osim"), "--exact", "--figure", str(t / "k.png")])
case("export_no_pose_writes_neither", "export", "no pose at delta", absent=("k.osim", "k.png"))(
    lambda t, s: ["export", str(SPH_URDF), "--osim", str(t / "k.osim"), "--start", "50", "--stop", "85",
                  "--knots", "5", "--figure", str(t / "k.png")])
case("export_damaged_mechanism_writes_neither", "export", "bad.urdf", absent=("k.osim", "k.png"))(
    lambda t, s: export(t, str(t / "k.osim"), "--figure", str(t / "k.png"), mech=_truncated_urdf(t)))
case("export_three_knots_writes_neither", "export", "--knots must be at least 4", absent=("k.osim", "k.png"))(
    lambda t, s: ["export", str(SPH_URDF), "--osim", str(t / "k.osim"), "--start", "50", "--stop", "80",
                  "--knots", "3", "--figure", str(t / "k.png")])


def _truncated_urdf(tmp: Path) -> Path:
    text = SPH_URDF.read_text()
    p = tmp / "bad.urdf"
    p.write_text(text[: len(text) // 2])
    return p


def _both_written(fig_name: str, magic: bytes):
    def ok(tmp: Path, out: str) -> None:
        osim, fig = tmp / "new" / "k.osim", tmp / "new" / fig_name
        assert "<CustomJoint" in osim.read_text() and osim.read_text().rstrip().endswith("</OpenSimDocument>")
        assert fig.read_bytes()[: len(magic)] == magic
        assert f"wrote {osim} and {fig}" in out
        assert not list(osim.parent.glob(".*.tmp"))

    return ok


case("export_figure_svg_in_new_folders", "export", ok=_both_written("k.SVG", b"<?xml"))(
    lambda t, s: export(t, str(t / "new" / "k.osim"), "--figure", str(t / "new" / "k.SVG")))
case("export_figure_without_suffix_is_a_png", "export", "'no suffix' is not a format", absent=("new",))(
    lambda t, s: export(t, str(t / "new" / "k.osim"), "--figure", str(t / "new" / "k")))


# ============================================================================ import-osim


def _damaged_osim(t: Path, s: dict[str, Path], change: Callable[[str], str | bytes]) -> str:
    text = change(s["gait_osim"].read_text())
    p = t / "bad.osim"
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return str(p)


def import_argv(t: Path, s: dict[str, Path], change: Callable[[str], str | bytes]) -> list[str]:
    return ["import-osim", _damaged_osim(t, s, change), "--joint", GAIT_JOINT, "--out", str(t / "k.urdf")]


def _sub(pattern: str, repl: str, flags: int = 0) -> Callable[[str], str]:
    def change(text: str) -> str:
        new, n = re.subn(pattern, repl, text, count=1, flags=flags)
        assert n == 1, f"{pattern!r} not in the exported model"
        return new

    return change


def _duplicate_joint(text: str) -> str:
    joint = re.search(r"<CustomJoint.*?</CustomJoint>", text, re.S)
    assert joint is not None
    return text.replace("</objects></JointSet>", joint.group(0) + "</objects></JointSet>")


OSIM_DAMAGE: dict[str, tuple[Callable[[str], str | bytes], tuple[str, ...]]] = {
    "truncated": (lambda x: x[: len(x) // 2], ("not an XML file",)),
    "empty": (lambda x: "", ("not an XML file",)),
    "binary": (lambda x: bytes(range(256)) * 4, ("bad.osim",)),
    "latin1": (lambda x: x.replace("opensim_gait2392_knee<", "caf\xe9<", 1).replace(
        '<Model name="opensim_gait2392_knee"', '<Model name="caf\xe9"').encode("latin-1"), ("not an XML file",)),
    "not_opensim": (lambda x: "<robot name='r'/>", ("not an OpenSim model",)),
    "opensim3": (_sub('Version="40000"', 'Version="30000"'), ("only OpenSim 4 models",)),
    "unknown_joint_type": (_sub(r"<CustomJoint (name=\"[^\"]+\">.*?)</CustomJoint>", r"<GimbalJoint \1</GimbalJoint>",
                                re.S), ("is a GimbalJoint; only a CustomJoint is read",)),
    "nan_coordinate_range": (_sub(r"<range>(\S+) ", r"<range>nan "), ("<Coordinate name='knee_angle_r'>",
                                                                       "is not finite")),
    "nan_coordinate_default": (_sub(r"<default_value>[^<]*<", "<default_value>NaN<"), ("<default_value>NaN",
                                                                                       "is not finite")),
    "reversed_coordinate_range": (_sub(r"<range>(\S+) (\S+)</range>", r"<range>\2 \1</range>"),
                                  ("<Coordinate name='knee_angle_r'>", "lower end is above the upper")),
    "overflowing_coordinate_range": (_sub(r"<range>(\S+) (\S+)</range>", r"<range>\1 1e308</range>"),
                                     ("not a finite angle in degrees",)),
    "nan_spline_value": (_sub(r"<y>(\S+) ", r"<y>nan "), ("<SimmSpline", "is not finite")),
    "spline_knots_not_increasing": (_sub(r"<x>(\S+) (\S+) ", r"<x>\2 \1 "), ("strictly increasing",)),
    "spline_knot_count": (_sub(r"<x>(\S+) ", "<x>"), ("knots and <y>",)),
    "unknown_function": (_sub(r"<SimmSpline name=\"function\">(.*?)</SimmSpline>",
                              r'<StepFunction name="function">\1</StepFunction>', re.S),
                         ("<StepFunction> is not supported",)),
    "missing_tibia_body": (_sub(r"<Body name=\"tibia_r\">.*?</Body>", "", re.S),
                           ("'/bodyset/tibia_r' is not a body of the model",)),
    "missing_femur_body": (_sub(r"<Body name=\"femur_r\">.*?</Body>", "", re.S),
                           ("'/bodyset/femur_r' is not a body of the model",)),
    "missing_offset_frame": (_sub(r"<socket_parent_frame>femur_r_offset<", "<socket_parent_frame>thigh_offset<"),
                             ("frame 'thigh_offset' is neither a body",)),
    "joint_on_one_body": (_sub(r"<socket_parent>/bodyset/tibia_r<", "<socket_parent>/bodyset/femur_r<"),
                          ("joins body 'femur_r' to itself",)),
    "missing_transform_axis": (_sub(r"<TransformAxis name=\"translation3\">.*?</TransformAxis>", "", re.S),
                               ("missing <TransformAxis name='translation3'>",)),
    "transform_axis_twice": (_sub(r"<TransformAxis name=\"translation3\">", '<TransformAxis name="translation2">'),
                             ("transform axis 'translation2' is defined twice",)),
    "zero_axis": (_sub(r"<axis>[^<]*</axis>", "<axis>0 0 0</axis>"), ("the axis must not be zero",)),
    "unknown_axis_coordinate": (_sub(r"<TransformAxis name=\"rotation1\"><coordinates>knee_angle_r<",
                                     '<TransformAxis name="rotation1"><coordinates>hip_flexion<'),
                                ("coordinate 'hip_flexion' is not a coordinate of the joint",)),
    "no_coordinates": (_sub(r"<coordinates><Coordinate.*?</coordinates>", "<coordinates></coordinates>", re.S),
                       ("coordinates: none",)),
    "no_spatial_transform": (_sub(r"<SpatialTransform>.*?</SpatialTransform>", "", re.S),
                             ("missing <SpatialTransform>",)),
    "joint_twice": (_duplicate_joint, ("joint 'opensim_gait2392_knee_joint' is defined twice",)),
}

for _name, (_change, _expect) in OSIM_DAMAGE.items():
    case(f"import_{_name}", "import-osim", "bad.osim", *_expect, absent=("k.urdf",))(
        lambda t, s, _c=_change: import_argv(t, s, _c))

case("import_unknown_joint", "import-osim", "no joint 'knee'", GAIT_JOINT, absent=("k.urdf",))(
    lambda t, s: ["import-osim", str(s["gait_osim"]), "--joint", "knee", "--out", str(t / "k.urdf")])
case("import_missing_file", "import-osim", "missing.osim", "cannot read", absent=("k.urdf",))(
    lambda t, s: ["import-osim", str(t / "missing.osim"), "--joint", GAIT_JOINT, "--out", str(t / "k.urdf")])
case("import_a_folder", "import-osim", "cannot read", absent=("k.urdf",))(
    lambda t, s: ["import-osim", str(t), "--joint", GAIT_JOINT, "--out", str(t / "k.urdf")])
case("import_out_under_a_file", "import-osim", "--out", "file.txt is a file", absent=("file.txt/k.urdf",))(
    lambda t, s: ["import-osim", str(s["gait_osim"]), "--joint", GAIT_JOINT, "--out", str(a_file(t) / "k.urdf")])
case("import_out_proc", "import-osim", "--out", "/proc is not writable", absent=(f"{PROC}/k.urdf",))(
    lambda t, s: ["import-osim", str(s["gait_osim"]), "--joint", GAIT_JOINT, "--out", f"{PROC}/k.urdf"])
case("import_out_is_the_model", "import-osim", "is also the input OpenSim model file")(
    lambda t, s: ["import-osim", str(s["gait_osim_copy"]), "--joint", GAIT_JOINT, "--out", str(s["gait_osim_copy"])])
case("import_out_without_joint", "import-osim", "give --joint NAME", absent=("k.urdf",))(
    lambda t, s: ["import-osim", str(s["gait_osim"]), "--out", str(t / "k.urdf")])


def _imported_moves_as_the_shipped_knee(tmp: Path, out: str) -> None:
    from kneeopt.kinematics.sweep import sweep
    from kneeopt.model import load_mechanism

    mech = load_mechanism(tmp / "new" / "k.urdf")
    shipped = load_mechanism(GAIT_URDF)
    j = shipped.joint("knee_angle_r")
    values = np.linspace(j.lower, j.upper, 6)  # the export's knots: there the splines are kneeopt's poses
    a, b = sweep(mech, "knee_angle_r", values), sweep(shipped, "knee_angle_r", values)
    assert a.feasible.all() and a.residual.max() < 1e-12
    assert np.abs(a.motion.poses - b.motion.poses).max() < 1e-9  # [m]
    assert "6 coupling closure(s)" in out


case("import_into_new_folders", "import-osim", ok=_imported_moves_as_the_shipped_knee)(
    lambda t, s: ["import-osim", str(s["gait_osim"]), "--joint", GAIT_JOINT, "--out", str(t / "new" / "k.urdf")])


# ============================================================================ show --html, run folders


def show(target: str | Path, html: str) -> list[str]:
    return ["show", str(target), "--html", html]


case("show_html_under_a_file", "show", "--html", "file.txt is a file", absent=("file.txt/k.html",))(
    lambda t, s: show(SPH_URDF, str(a_file(t) / "k.html")))
case("show_html_proc", "show", "--html", "/proc is not writable", absent=(f"{PROC}/k.html",))(
    lambda t, s: show(SPH_URDF, f"{PROC}/k.html"))
case("show_html_sys", "show", "--html", "/sys is not writable", absent=(f"{SYS}.html",))(
    lambda t, s: show(SPH_URDF, f"{SYS}.html"))
case("show_html_a_folder", "show", "--html", "is a folder")(lambda t, s: show(SPH_URDF, str(t)))
case("show_html_is_the_mechanism", "show", "--html", "is also the input mechanism file")(
    lambda t, s: show(s["sph_copy"], str(s["sph_copy"])))
case("show_html_is_the_motion", "show", "--html", "is also the input --motion file")(
    lambda t, s: ["show", str(SPH_URDF), "--motion", str(s["motion_copy"]), "--html", str(s["motion_copy"])])
case("show_html_is_a_file_of_the_run", "show", "--html", "is also the input run folder's leg.urdf file")(
    lambda t, s: show(s["run"], str(s["run"] / "leg.urdf")))
case("show_missing_mechanism", "show", "missing.urdf", absent=("k.html",))(
    lambda t, s: show(t / "missing.urdf", str(t / "k.html")))
case("show_missing_run_folder", "show", "run/: not found", absent=("k.html",))(
    lambda t, s: show(str(t / "run") + "/", str(t / "k.html")))
case("show_empty_folder", "show", "not the output of a 'markers' problem", absent=("k.html",))(
    lambda t, s: (t.joinpath("empty").mkdir(), show(t / "empty", str(t / "k.html")))[1])


def damaged_run(t: Path, s: dict[str, Path], name: str, change: Callable[[str], str] | None) -> Path:
    run = t / "run"
    shutil.copytree(s["run"], run)
    if change is None:
        (run / name).unlink()
    else:
        (run / name).write_text(change((run / name).read_text()))
    return run


def _ragged(text: str) -> str:
    lines = text.splitlines()
    lines[2] = lines[2].rsplit(",", 1)[0]  # a row one cell short
    return "\n".join(lines) + "\n"


RUN_DAMAGE: dict[str, tuple[str, Callable[[str], str] | None, tuple[str, ...]]] = {
    "no_leg": ("leg.urdf", None, ("no leg.urdf",)),
    "no_configurations": ("configurations.csv", None, ("no configurations.csv",)),
    "no_markers": ("markers.csv", None, ("no markers.csv",)),
    "truncated_leg": ("leg.urdf", lambda x: x[: len(x) // 2], ("leg.urdf",)),
    "configurations_header": ("configurations.csv", lambda x: x.replace("time_s", "t", 1),
                              ("configurations.csv: line 1",)),
    "configurations_no_rows": ("configurations.csv", lambda x: x.splitlines()[0] + "\n",
                               ("configurations.csv: no solved frame",)),
    "configurations_ragged_row": ("configurations.csv", _ragged, ("configurations.csv",)),
    "configurations_not_a_number": ("configurations.csv", lambda x: re.sub(r"\n(\d+),", r"\n\1,oops,", x, count=1),
                                    ("configurations.csv",)),
    "markers_header": ("markers.csv", lambda x: x.replace("_x_m", "_x_mm", 1), ("markers.csv: line 1",)),
    "markers_not_a_number": ("markers.csv", lambda x: re.sub(r"\n(\d+),([^,]*),([^,\n]*)", r"\n\1,\2,abc", x, count=1),
                             ("markers.csv", "is not a number")),
    "markers_ragged_row": ("markers.csv", _ragged, ("markers.csv",)),
    "result_truncated": ("result.json", lambda x: x[: len(x) // 2], ("not the output of a 'markers' problem",)),
    "result_other_kind": ("result.json", lambda x: x.replace('"kind": "markers"', '"kind": "estimation"', 1),
                          ("not the output of a 'markers' problem",)),
}

for _name, (_file, _change, _expect) in RUN_DAMAGE.items():
    case(f"show_run_{_name}", "show", *_expect, absent=("k.html",))(
        lambda t, s, _f=_file, _c=_change: show(damaged_run(t, s, _f, _c), str(t / "k.html")))


def _html_written(rel: str):
    def ok(tmp: Path, out: str) -> None:
        p = tmp / rel
        text = p.read_text()
        assert text.lstrip().lower().startswith("<!doctype html") or "<html" in text[:2000]
        assert f"wrote {p}" in out
        assert not list(p.parent.glob(".*.tmp"))

    return ok


case("show_html_in_new_folders", "show", ok=_html_written("a/b/k.html"))(
    lambda t, s: show(SPH_URDF, str(t / "a" / "b" / "k.html")))
case("show_run_html", "show", ok=_html_written("k.html"))(lambda t, s: show(s["run"], str(t / "k.html")))


# ============================================================================ output folders of the other commands


def sweep(out: str) -> list[str]:
    return ["sweep", str(SPH_URDF), "--driver", "delta", "--start", "60", "--stop", "61", "--step", "1",
            "--no-figure", "--out", out]


case("sweep_out_proc", "sweep", "--out", "/proc is not writable", absent=(PROC,))(lambda t, s: sweep(PROC))
case("sweep_out_sys_existing_folder", "sweep", "--out /sys/kernel: folder is not writable")(
    lambda t, s: sweep("/sys/kernel"))
case("sweep_out_under_a_file", "sweep", "file.txt is a file", absent=("file.txt/o",))(
    lambda t, s: sweep(str(a_file(t) / "o")))
case("sweep_out_name_too_long", "sweep", "more than the")(lambda t, s: sweep(str(t / ("o" * 300))))
case("centre_out_proc", "centre", "--out", "/proc is not writable", absent=(PROC,))(
    lambda t, s: ["centre", str(s["motion_copy"]), "--no-check", "--out", PROC])


# ============================================================================ the runner


@pytest.fixture(scope="module")
def shared(tmp_path_factory) -> dict[str, Path]:
    """The inputs cases damage: an exported .osim of the shipped Gait2392 knee, a solved 'markers' run, copies."""
    from test_markers_mko import write_problem

    tmp = tmp_path_factory.mktemp("corpus_inputs")
    gait = tmp / "gait2392.osim"
    assert main(["export", str(GAIT_URDF), "--osim", str(gait), "--knots", "6"]) == 0
    mk = tmp / "markers"
    mk.mkdir()
    problem, _, _ = write_problem(mk, np.random.default_rng(7))
    assert main(["solve", str(problem), "--out", str(mk / "out"), "--quiet"]) == 0
    copies = {}
    for key, src in (("sph_copy", SPH_URDF), ("gait_osim_copy", gait)):
        copies[key] = tmp / f"copy_{src.name}"
        shutil.copy(src, copies[key])
    motion = tmp / "motion.csv"
    assert main(sweep(str(tmp / "sw"))) == 0
    shutil.copy(tmp / "sw" / "sweep.csv", motion)
    return {"gait_osim": gait, "run": mk / "out", "motion_copy": motion, **copies}


class Hang(Exception):
    pass


def _alarm(signum, frame):  # pragma: no cover - only when a case hangs
    raise Hang("the case ran for more than 60 s")


def _digests(paths: list[Path]) -> dict[Path, bytes]:
    return {p: p.read_bytes() for p in paths if p.is_file()}


@pytest.mark.parametrize("c", CASES, ids=[c.cid for c in CASES])
def test_corpus_case(c: Case, shared, tmp_path, capsys):
    inputs = _digests([q for p in shared.values() for q in ([p] if p.is_file() else sorted(p.rglob("*")))])
    argv = c.build(tmp_path, shared)
    capsys.readouterr()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(60)
    try:
        code = main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    assert _digests(list(inputs)) == inputs, "a case changed one of the shared input files"
    leftovers = [p for p in tmp_path.rglob("*") if p.name.startswith(".kneeopt-probe-") or
                 (p.name.startswith(".") and p.name.endswith(".tmp"))]
    assert not leftovers, leftovers
    if c.ok is not None:
        assert code == 0, err
        c.ok(tmp_path, out)
        return
    assert_one_error_line(c.command, code, out, err, c.expect)
    for rel in c.absent:
        p = Path(rel) if rel.startswith("/") else tmp_path / rel
        assert not p.exists(), f"{p} was written by a refused run"


def test_corpus_size_and_spread():
    by_command = Counter(c.command for c in CASES)
    assert len(CASES) >= 35 and len({c.cid for c in CASES}) == len(CASES)
    assert {"zoo", "export", "import-osim", "show"} <= set(by_command)
    assert all(by_command[k] >= 8 for k in ("zoo", "export", "import-osim", "show")), by_command
    refused = [c for c in CASES if c.ok is None]
    assert all(c.expect for c in refused)  # every refusal names what it is about
    assert sum(bool(c.absent) for c in refused) >= 30


def test_result_json_of_the_run_is_a_markers_run(shared):
    """The damaged run folders are made from a real 'markers' run (the undamaged one is shown: show_run_html)."""
    assert json.loads((shared["run"] / "result.json").read_text())["kind"] == "markers"
