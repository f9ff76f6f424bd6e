"""A corpus of damaged inputs for every command, each run through the CLI in-process.

Every case is a damaged file or option made from the shipped files. A case is either refused
(exit 1, one stderr line ``kneeopt CMD: error: ...`` that names what the case damaged, after at
most kneeopt's own one-line warnings, no traceback) or, where the damage leaves a valid input,
handled correctly (exit 0 and the same answer as the undamaged input). No case may raise, hang, or exit 0 with a wrong answer.
"""

from __future__ import annotations

import json
import re
import signal
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_one_error_line

from kneeopt.cli import main

ROOT = Path(__file__).resolve().parents[1]
SPH_URDF = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"
RRPP_URDF = ROOT / "urdf" / "arredondo2019_rrpp_4sps.urdf"
REF_CSV = ROOT / "data" / "ciszkiewicz2014_reference20.csv"
PARAMS_CSV = ROOT / "data" / "ciszkiewicz2014_parameters.csv"
EST20 = ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"
SYN = ROOT / "problems" / "arredondo2019_synthetic.toml"

SPH = SPH_URDF.read_text()
RRPP = RRPP_URDF.read_text()
REF = REF_CSV.read_text()
BINARY = bytes(range(256)) * 8 + b"\x89PNG\r\n\x1a\n\xff\xfe\x00\x00"


@dataclass
class Case:
    cid: str
    command: str
    build: object  # (tmp: Path) -> argv
    expect: tuple = ()  # substrings of the error line; empty with `ok`
    ok: object = None  # (tmp, stdout) -> None: the damage leaves a valid input; check the answer
    tags: set = field(default_factory=set)


CASES: list[Case] = []


def case(cid, command, *expect, ok=None):
    def deco(fn):
        CASES.append(Case(cid, command, fn, tuple(expect), ok))
        return fn

    return deco


def put(tmp: Path, name: str, content) -> str:
    p = tmp / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content)
    return str(p)


# ============================================================================ URDF (sweep, show)


def sweep_argv(urdf, *extra):
    return ["sweep", urdf, "--driver", "delta", "--start", "60", "--stop", "60", "--step", "1", "--no-figure",
            "--out", str(Path(urdf).parent / "out"), *extra]


URDF_DAMAGE = {
    "binary": BINARY,
    "empty": "",
    "truncated": SPH[: len(SPH) // 2],
    "plain_text": "this is not a mechanism\n",
    "latin1_byte": SPH.replace('name="ciszkiewicz2014_spherical"', 'name="caf\xe9"').encode("latin-1"),
    "utf16": SPH.encode("utf-16"),
    "nul_byte": SPH.replace("<link name=\"femur\"/>", "<link name=\"femur\"/>\x00"),
    "root_not_robot": SPH.replace("<robot", "<robt", 1).replace("</robot>", "</robt>"),
    "version_99": SPH.replace('version="1"', 'version="99"'),
    "version_text": SPH.replace('version="1"', 'version="one"'),
    "xyz_nan": SPH.replace('xyz="0.0178 -0.0038 -0.0007"', 'xyz="nan -0.0038 -0.0007"'),
    "xyz_two_numbers": SPH.replace('xyz="0.0178 -0.0038 -0.0007"', 'xyz="0.0178 -0.0038"'),
    "xyz_text": SPH.replace('xyz="0.0178 -0.0038 -0.0007"', 'xyz="left up front"'),
    "xyz_inf": SPH.replace('xyz="0.0178 -0.0038 -0.0007"', 'xyz="inf 0 0"'),
    "xyz_missing": SPH.replace(' xyz="0.0178 -0.0038 -0.0007"', ""),
    "closure_unknown_point": SPH.replace('point2="B1" length', 'point2="B7" length'),
    "closure_negative_length": SPH.replace('length="0.0366"', 'length="-0.0366"'),
    "closure_zero_length": SPH.replace('length="0.0366"', 'length="0"'),
    "closure_length_inf": SPH.replace('length="0.0366"', 'length="inf"'),
    "closure_length_text": SPH.replace('length="0.0366"', 'length="long"'),
    "closure_unknown_type": SPH.replace('type="distance" point1="A1"', 'type="rope" point1="A1"'),
    "closure_duplicate_name": SPH.replace('name="d22"', 'name="d11"'),
    "duplicate_point": SPH.replace('name="B2" link="femur"', 'name="B1" link="femur"'),
    "point_unknown_link": SPH.replace('name="B2" link="femur"', 'name="B2" link="fibula"'),
    "joint_type_hinge": SPH.replace('type="spherical"', 'type="hinge"'),
    "joint_parent_missing": SPH.replace('<parent link="tibia"/>', '<parent link="patella"/>'),
    "joint_no_child": SPH.replace('<child link="femur"/>', ""),
    "two_kneeopt": SPH.replace("</robot>", '<kneeopt version="1"/>\n</robot>'),
    "unknown_kneeopt_element": SPH.replace("</kneeopt>", '<ligament name="x"/>\n</kneeopt>'),
    "driver_unknown_vertex": SPH.replace('vertex="A1"', 'vertex="Z9"'),
    "driver_bad_type": SPH.replace('type="angle" vertex', 'type="speed" vertex'),
    "pivot_unknown_point": SPH.replace('child_point="A3f"', 'child_point="Q"'),
    "pivot_wrong_link": SPH.replace('child_point="A3f"', 'child_point="A3"'),
    "fixed_unknown": SPH.replace('fixed="tibia"', 'fixed="pelvis"'),
    "fixed_is_moving": SPH.replace('moving="femur"', 'moving="tibia"'),
    "duplicate_link": SPH.replace('<link name="femur"/>', '<link name="tibia"/>'),
    "unclosed_tag": SPH.replace("</kneeopt>", ""),
    "deleted_kneeopt_line": "\n".join(ln for ln in SPH.splitlines() if "<kneeopt" not in ln),
}
URDF_EXPECT = {"xyz_nan": "xyz", "xyz_two_numbers": "xyz", "xyz_text": "xyz", "xyz_inf": "xyz", "xyz_missing": "xyz",
               "version_99": "version", "version_text": "version", "closure_unknown_point": "B7",
               "closure_negative_length": "length", "closure_zero_length": "length", "closure_length_inf": "length",
               "closure_length_text": "length", "closure_unknown_type": "rope", "joint_type_hinge": "hinge",
               "joint_parent_missing": "patella", "point_unknown_link": "fibula", "driver_unknown_vertex": "Z9",
               "driver_bad_type": "speed", "fixed_unknown": "pelvis", "latin1_byte": "UTF-8", "utf16": "UTF-8",
               "binary": "UTF-8"}

for _name, _content in URDF_DAMAGE.items():
    def _build(tmp, _c=_content):
        return sweep_argv(put(tmp, "bad.urdf", _c))

    case(f"urdf_sweep_{_name}", "sweep", "bad.urdf", URDF_EXPECT.get(_name, ""))(_build)

for _name in ("binary", "version_99", "xyz_nan", "closure_unknown_point", "truncated", "latin1_byte"):
    def _build(tmp, _c=URDF_DAMAGE[_name]):
        return ["show", put(tmp, "bad.urdf", _c), "--html", str(tmp / "k.html")]

    case(f"urdf_show_{_name}", "show", "bad.urdf", URDF_EXPECT.get(_name, ""))(_build)

RRPP_DAMAGE = {
    "limit_reversed": RRPP.replace('lower="-0.1" upper="0.1"', 'lower="0.1" upper="-0.1"', 1),
    "axis_zero": RRPP.replace('<axis xyz="0 0 1.0"/>', '<axis xyz="0 0 0"/>', 1),
    "limit_nan": RRPP.replace('lower="-0.1"', 'lower="nan"', 1),
}
for _name, _content in RRPP_DAMAGE.items():
    def _build(tmp, _c=_content):
        return ["sweep", put(tmp, "rrpp.urdf", _c), "--driver", "theta1", "--start", "10", "--stop", "10",
                "--step", "1", "--no-figure", "--out", str(tmp / "o")]

    case(f"urdf_rrpp_{_name}", "sweep", "rrpp.urdf")(_build)


# ============================================================================ sweep options


def _sweep_opts(*opts, urdf=SPH_URDF, driver="delta", start="60", stop="60", step="1"):
    def build(tmp):
        return ["sweep", str(urdf), "--driver", driver, "--start", start, "--stop", stop, "--step", step,
                "--no-figure", "--out", str(tmp / "o"), *opts]

    return build


for _cid, _b, _e in [
    ("step_zero", _sweep_opts(step="0"), "--step"),
    ("step_negative", _sweep_opts(step="-1"), "--step"),
    ("step_nan", _sweep_opts(step="nan"), "--step"),
    ("step_tiny", _sweep_opts(start="50", stop="80", step="1e-9"), "--max-poses"),
    ("step_tiny_max_poses_small", _sweep_opts("--max-poses", "10", start="50", stop="80", step="1"), "--max-poses"),
    ("max_poses_zero", _sweep_opts("--max-poses", "0"), "--max-poses"),
    ("max_poses_negative", _sweep_opts("--max-poses", "-3"), "--max-poses"),
    ("start_inf", _sweep_opts(start="inf"), "--start"),
    ("stop_nan", _sweep_opts(stop="nan"), "--stop"),
    ("start_outside_range", _sweep_opts(start="200", stop="200"), "delta"),
    ("unknown_driver", _sweep_opts(driver="omega"), "omega"),
    ("empty_driver", _sweep_opts(driver=""), "driver"),
    ("set_no_equals", _sweep_opts("--set", "knee"), "--set"),
    ("set_not_one_dof", _sweep_opts("--set", "knee=5"), "knee"),
    ("set_not_a_number", _sweep_opts("--set", "theta2=abc", urdf=RRPP_URDF, driver="theta1", start="10", stop="10"),
     "abc"),
    ("set_nan", _sweep_opts("--set", "theta2=nan", urdf=RRPP_URDF, driver="theta1", start="10", stop="10"), "theta2"),
    ("set_the_driver", _sweep_opts("--set", "theta1=5", urdf=RRPP_URDF, driver="theta1", start="10", stop="10"),
     "theta1"),
    ("set_beyond_limit", _sweep_opts("--set", "theta2=120", urdf=RRPP_URDF, driver="theta1", start="10", stop="10"),
     "theta2"),
    ("set_twice", _sweep_opts("--set", "theta2=1", "--set", "theta2=2", urdf=RRPP_URDF, driver="theta1", start="10",
                              stop="10"), "theta2"),
    ("driver_beyond_limit", _sweep_opts(urdf=RRPP_URDF, driver="theta1", start="200", stop="200"), "theta1"),
    ("no_feasible_value", _sweep_opts(start="10", stop="20"), "delta"),
    ("urdf_missing", lambda tmp: sweep_argv(str(tmp / "nothing.urdf")), "nothing.urdf"),
    ("urdf_is_folder", lambda tmp: sweep_argv(str(tmp)), "folder"),
]:
    case(f"sweep_{_cid}", "sweep", _e)(_b)


# ============================================================================ motion CSV (centre, analyze, show)

REF_LINES = REF.splitlines()
REF_HEADER = next(i for i, ln in enumerate(REF_LINES) if not ln.startswith("#"))
COLS = REF_LINES[REF_HEADER].split(",")


def set_cell(row: int, column: str, value: str, text: str = REF) -> str:
    """The reference CSV with data row ``row`` (0-based), ``column`` set to ``value``."""
    lines = text.splitlines()
    k = REF_HEADER + 1 + row
    cells = lines[k].split(",")
    cells[COLS.index(column)] = value
    lines[k] = ",".join(cells)
    return "\n".join(lines) + "\n"


def scale_rotation(row: int, factor: float) -> str:
    lines = REF.splitlines()
    k = REF_HEADER + 1 + row
    cells = lines[k].split(",")
    for c in [f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)]:
        j = COLS.index(c)
        cells[j] = repr(float(cells[j]) * factor)
    lines[k] = ",".join(cells)
    return "\n".join(lines) + "\n"


def _flip_rows(k: int) -> str:
    lines = REF.splitlines()
    cells = lines[REF_HEADER + 1 + k].split(",")
    for c in ("r31", "r32", "r33"):
        j = COLS.index(c)
        cells[j] = repr(-float(cells[j]))
    lines[REF_HEADER + 1 + k] = ",".join(cells)
    return "\n".join(lines) + "\n"


def _shift(row: int, column: str, delta: float) -> str:
    v = float(REF_LINES[REF_HEADER + 1 + row].split(",")[COLS.index(column)])
    return set_cell(row, column, repr(v + delta))


MOTION_DAMAGE = {
    "binary": (BINARY, "UTF-8"),
    "empty": ("", "header"),
    "comments_only": ("# fixed_frame=tibia\n# moving_frame=femur\n", "header"),
    "header_only": ("\n".join(REF_LINES[: REF_HEADER + 1]) + "\n", "no data rows"),
    "latin1": (REF.replace("fixed_frame=tibia", "fixed_frame=tibi\xe4").encode("latin-1"), "UTF-8"),
    "utf16": (REF.encode("utf-16"), "UTF-8"),
    "no_translation_columns": (REF.replace("px_mm", "qx_mm"), "px_mm"),
    "no_rotation_no_angles": (REF.replace("r11", "s11").replace("alpha_deg", "a_deg"), "alpha_deg"),
    "nan_r11": (set_cell(2, "r11", "nan"), "r11"),
    "text_px": (set_cell(3, "px_mm", "twenty"), "px_mm"),
    "inf_py": (set_cell(1, "py_mm", "inf"), "py_mm"),
    "nan_beta_with_rotation": (set_cell(4, "beta_deg", "nan"), "beta_deg"),
    "beta_plus_5deg": (_shift(4, "beta_deg", 5.0), "beta_deg"),
    "alpha_plus_1deg": (_shift(2, "alpha_deg", 1.0), "alpha_deg"),
    "gamma_minus_0p01deg": (_shift(6, "gamma_deg", -0.01), "gamma_deg"),
    "rotation_scaled_5": (scale_rotation(3, 5.0), "row 5"),
    "rotation_scaled_1p001": (scale_rotation(3, 1.001), "row 5"),
    "rotation_reflected": (_flip_rows(2), "row 4"),
    "short_row": ("\n".join(REF_LINES[:-1] + [",".join(REF_LINES[-1].split(",")[:10])]) + "\n", "row"),
    "nan_driver": (set_cell(0, "driver_deg", "nan"), "driver_deg"),
    "text_driver": (set_cell(0, "driver_deg", "ten"), "driver_deg"),
    "empty_cell_pz": (set_cell(5, "pz_mm", ""), "pz_mm"),
    "header_repeated": (REF + REF_LINES[REF_HEADER] + "\n", "row"),
    "nul_in_cell": (set_cell(1, "px_mm", "0.1\x000"), "NUL"),
}
for _name, (_content, _exp) in MOTION_DAMAGE.items():
    def _build(tmp, _c=_content):
        return ["centre", put(tmp, "motion.csv", _c), "--no-check", "--out", str(tmp / "c")]

    case(f"motion_centre_{_name}", "centre", "motion.csv", _exp)(_build)

for _name in ("binary", "nan_beta_with_rotation", "beta_plus_5deg", "rotation_scaled_5", "text_px", "header_only"):
    _content, _exp = MOTION_DAMAGE[_name]

    def _build(tmp, _c=_content):
        return ["analyze", put(tmp, "motion.csv", _c), "--task", "mt3", "--out", str(tmp / "a")]

    case(f"motion_analyze_{_name}", "analyze", "motion.csv", _exp)(_build)

    def _build(tmp, _c=_content):
        return ["show", str(SPH_URDF), "--motion", put(tmp, "motion.csv", _c), "--html", str(tmp / "k.html")]

    case(f"motion_show_{_name}", "show", "motion.csv", _exp)(_build)


def _centre_of(stdout: str) -> list[float]:
    line = next(ln for ln in stdout.splitlines() if ln.startswith("centre in tibia"))
    return [float(v) for v in line.split("(")[1].split(")")[0].split(",")]


def _centre_ok(expected=None):
    def check(tmp, stdout):
        got = _centre_of(stdout)
        np.testing.assert_allclose(got, [-3.0, 20.0, -10.0], atol=1e-5)  # A3 of the published set

    return check


# damage that leaves a valid motion: the answer is the undamaged one
for _name, _content in {
    "crlf_line_ends": REF.replace("\n", "\r\n"),
    "nan_in_unused_column": set_cell(3, "closure_residual_mm", "nan"),
    "extra_comment_lines": REF.replace("sample,", "# a note\n# another=note\nsample,", 1),
    "blank_lines": REF.replace("\n1,", "\n\n\n1,", 1),
    "angles_only": "\n".join(",".join(c for c, h in zip(ln.split(","), COLS) if not h.startswith("r") or h == "r")
                             if not ln.startswith("#") else ln for ln in REF_LINES) + "\n",
}.items():
    def _build(tmp, _c=_content):
        return ["centre", put(tmp, "motion.csv", _c), "--no-check", "--out", str(tmp / "c")]

    case(f"motion_centre_valid_{_name}", "centre", ok=_centre_ok())(_build)


def _sweep_row(tmp) -> dict:
    import csv

    lines = [ln for ln in (tmp / "out" / "sweep.csv").read_text().splitlines() if not ln.startswith("#")]
    return {k: float(v) for k, v in next(csv.DictReader(lines)).items()}


def _same_sweep_as_shipped(tmp, stdout):
    got = _sweep_row(tmp)
    clean = tmp / "clean"
    clean.mkdir()
    assert main(sweep_argv(put(clean, "k.urdf", SPH))) == 0
    want = _sweep_row(clean)
    assert got.keys() == want.keys()
    for k in want:
        assert abs(got[k] - want[k]) < 1e-9, k


# damage that leaves a valid mechanism: the sweep is the shipped file's
for _name, _content in {
    "crlf_line_ends": SPH.replace("\n", "\r\n"),
    "extra_comments": SPH.replace("<link name=\"femur\"/>", "<!-- a comment -->\n<link name=\"femur\"/>"),
    "no_version": SPH.replace(' version="1"', ""),
    "utf8_bom": "\ufeff" + SPH,
    "tabs_in_xyz": SPH.replace('xyz="0.0178 -0.0038 -0.0007"', 'xyz="0.0178\t-0.0038  -0.0007"'),
}.items():
    case(f"urdf_sweep_valid_{_name}", "sweep", ok=_same_sweep_as_shipped)(
        lambda tmp, _c=_content: sweep_argv(put(tmp, "k.urdf", _c)))


def _motion_with(n: int, same: bool = False) -> str:
    lines = REF_LINES[: REF_HEADER + 1] + [REF_LINES[REF_HEADER + 1]] * (n if same else 0)
    if not same:
        lines = REF_LINES[: REF_HEADER + 1 + n]
    return "\n".join(lines) + "\n"


for _cid, _argv, _exp in [
    ("one_pose", lambda t: ["centre", put(t, "motion.csv", _motion_with(1)), "--no-check", "--out", str(t / "c")],
     "motion.csv"),
    ("identical_poses", lambda t: ["centre", put(t, "motion.csv", _motion_with(5, same=True)), "--no-check", "--out",
                                   str(t / "c")], "motion.csv"),
    ("missing_file", lambda t: ["centre", str(t / "none.csv"), "--out", str(t / "c")], "none.csv"),
]:
    case(f"centre_{_cid}", "centre", _exp)(_argv)


# ============================================================================ analyze options


def _an(task, *opts):
    return lambda t: ["analyze", str(REF_CSV), "--task", task, "--out", str(t / "a"), *opts]


for _cid, _b, _e in [
    ("mt1_radius_negative", _an("mt1", "--radius-mm", "-5"), "--radius-mm"),
    ("mt1_radius_zero", _an("mt1", "--radius-mm", "0"), "--radius-mm"),
    ("mt1_radius_nan", _an("mt1", "--radius-mm", "nan"), "--radius-mm"),
    ("mt1_phases_reversed", _an("mt1", "--phases", "50", "20"), "phase"),
    ("mt1_phases_nan", _an("mt1", "--phases", "nan", "20"), "phase"),
    ("mt1_extension_word", _an("mt1", "--extension", "middle"), "middle"),
    ("mt1_extension_index", _an("mt1", "--extension", "999"), "999"),
    ("mt2_neutral_word", _an("mt2", "--neutral", "centre"), "centre"),
    ("mt2_neutral_index", _an("mt2", "--neutral", "-999"), "-999"),
    ("mt2_axis_letter", _an("mt2", "--internal-axis", "w"), "w"),
    ("mt2_axis_zero", _an("mt2", "--internal-axis", "0,0,0"), "axis"),
    ("mt2_axis_nan", _an("mt2", "--internal-axis", "nan,0,1"), "axis"),
    ("mt3_step_zero", _an("mt3", "--step", "0"), "--step"),
    ("mt3_step_negative", _an("mt3", "--step", "-2"), "--step"),
    ("mt3_step_too_large", _an("mt3", "--step", "500"), "--step"),
    ("mt3_one_pose", lambda t: ["analyze", put(t, "m.csv", _motion_with(1)), "--task", "mt3", "--out", str(t / "a")],
     "pose"),
    ("missing_file", lambda t: ["analyze", str(t / "no.csv"), "--task", "mt1", "--out", str(t / "a")], "no.csv"),
]:
    case(f"analyze_{_cid}", "analyze", _e)(_b)


# ============================================================================ show options

for _cid, _b, _e in [
    ("fps_zero", lambda t: ["show", str(SPH_URDF), "--fps", "0", "--html", str(t / "k.html")], "--fps"),
    ("fps_nan", lambda t: ["show", str(SPH_URDF), "--fps", "nan", "--html", str(t / "k.html")], "--fps"),
    ("fps_inf", lambda t: ["show", str(SPH_URDF), "--fps", "inf", "--html", str(t / "k.html")], "--fps"),
    ("screw_without_motion", lambda t: ["show", str(SPH_URDF), "--screw-axes", "--html", str(t / "k.html")],
     "--motion"),
    ("target_count", lambda t: ["show", str(SPH_URDF), "--motion", str(REF_CSV), "--target",
                                put(t, "target.csv", _motion_with(3)), "--html", str(t / "k.html")], "target"),
    ("target_binary", lambda t: ["show", str(SPH_URDF), "--motion", str(REF_CSV), "--target",
                                 put(t, "target.csv", BINARY), "--html", str(t / "k.html")], "target.csv"),
]:
    case(f"show_{_cid}", "show", _e)(_b)


# ============================================================================ problem files (solve, sensitivity)


def est_text(**changes) -> str:
    """estimate20 with absolute paths; ``changes`` replace exact substrings (old -> new)."""
    text = EST20.read_text()
    text = text.replace('"../urdf/', f'"{ROOT}/urdf/').replace('"../data/', f'"{ROOT}/data/')
    return text


def est(old: str, new: str, count: int = 1) -> str:
    text = est_text()
    assert old in text, old
    return text.replace(old, new, count)


def est_append(extra: str) -> str:
    return est_text() + "\n" + extra + "\n"


def _solve(content, *opts, name="problem.toml"):
    return lambda t: ["solve", put(t, name, content), "--quiet", "--out", str(t / "o"), *opts]


W = "[objective.weights]      # w_i = 1 as in the seed (Eq. 2.22-2.23)\nbeta = 1.0\ngamma = 1.0\npx = 1.0\npy = 1.0\npz = 1.0"
PROBLEM_DAMAGE = {
    "binary": (BINARY, "UTF-8"),
    "latin1": (est_text().replace("section 3", "secci\xf3n 3").encode("latin-1"), "UTF-8"),
    "not_toml": ("kind = estimation\n[[[", "TOML"),
    "empty": ("", "kind"),
    "kind_unknown": (est('kind = "estimation"', 'kind = "magic"'), "kind"),
    "kind_number": (est('kind = "estimation"', "kind = 3"), "kind"),
    "mechanism_missing_file": (est("ciszkiewicz2014_spherical.urdf", "nothing.urdf"), "mechanism"),
    "mechanism_key_missing": (est(f'mechanism = "{ROOT}/urdf/ciszkiewicz2014_spherical.urdf"', ""), "mechanism"),
    "flexion_empty": (est("flexion_deg = [0, 10, 20, 30, 40, 50, 60, 70, 80]", "flexion_deg = []"), "flexion_deg"),
    "flexion_one": (est("flexion_deg = [0, 10, 20, 30, 40, 50, 60, 70, 80]", "flexion_deg = [10]"), "flexion_deg"),
    "flexion_absent_pose": (est("flexion_deg = [0, 10,", "flexion_deg = [5, 10,"), "flexion_deg"),
    "flexion_text": (est("flexion_deg = [0, 10,", 'flexion_deg = ["zero", 10,'), "flexion_deg"),
    "flexion_nan": (est("flexion_deg = [0, 10,", "flexion_deg = [nan, 10,"), "flexion_deg"),
    "flexion_duplicate": (est("flexion_deg = [0, 10,", "flexion_deg = [10, 10,"), "flexion_deg"),
    "flexion_not_list": (est("flexion_deg = [0, 10, 20, 30, 40, 50, 60, 70, 80]", "flexion_deg = 10"), "flexion_deg"),
    "free_empty": (re.sub(r"free = \[[^\]]*\]", "free = []", est_text()), "free"),
    "free_unknown": (est('free = ["d11"', 'free = ["d99"'), "d99"),
    "free_duplicate": (est('free = ["d11", "d22"', 'free = ["d11", "d11"'), "d11"),
    "free_number": (est('free = ["d11"', "free = [11"), "free"),
    "plus_minus_zero": (est("plus_minus_mm = 5.0", "plus_minus_mm = 0.0"), "plus_minus_mm"),
    "plus_minus_negative": (est("plus_minus_mm = 5.0", "plus_minus_mm = -1.0"), "plus_minus_mm"),
    "plus_minus_nan": (est("plus_minus_mm = 5.0", "plus_minus_mm = nan"), "plus_minus_mm"),
    "plus_minus_text": (est("plus_minus_mm = 5.0", 'plus_minus_mm = "5 mm"'), "plus_minus_mm"),
    "bounds_zero_width": (est("plus_minus_mm = 5.0", "plus_minus_mm = 5.0\n[parameters.bounds_mm]\nd11 = [36.6, 36.6]"),
                          "d11"),
    "bounds_exclude_initial": (est("plus_minus_mm = 5.0", "plus_minus_mm = 5.0\n[parameters.bounds_mm]\nd11 = [40, 41]"),
                               "d11"),
    "bounds_three": (est("plus_minus_mm = 5.0", "plus_minus_mm = 5.0\n[parameters.bounds_mm]\nd11 = [30, 40, 50]"),
                     "d11"),
    "bounds_reversed": (est("plus_minus_mm = 5.0", "plus_minus_mm = 5.0\n[parameters.bounds_mm]\nd11 = [40, 30]"),
                        "d11"),
    "bounds_not_free": (est("plus_minus_mm = 5.0", "plus_minus_mm = 5.0\n[parameters.bounds_mm]\nq5 = [1, 2]"), "q5"),
    "initial_unknown": (est("plus_minus_mm = 5.0", "plus_minus_mm = 5.0\n[parameters.initial_mm]\nzz = 1"), "zz"),
    "initial_nan": (est("plus_minus_mm = 5.0", "plus_minus_mm = 5.0\n[parameters.initial_mm]\nd11 = nan"), "d11"),
    "weights_all_zero": (est(W, "[objective.weights]\nbeta = 0.0\ngamma = 0\npx = 0\npy = 0\npz = 0"), "weights"),
    "weights_negative": (est("beta = 1.0", "beta = -1.0"), "beta"),
    "weights_nan": (est("beta = 1.0", "beta = nan"), "beta"),
    "weights_inf": (est("beta = 1.0", "beta = inf"), "beta"),
    "weights_unknown": (est("beta = 1.0", "delta = 1.0"), "delta"),
    "weights_alpha": (est("beta = 1.0", "beta = 1.0\nalpha = 1.0"), "alpha"),
    "normalise_unknown": (est('normalise = "range"', 'normalise = "zscore"'), "normalise"),
    "regularisation_negative": (est("regularisation = 0.0", "regularisation = -0.5"), "regularisation"),
    "unknown_top_key": (est('driver = "flexion"', 'driver = "flexion"\ncolour = "red"'), "colour"),
    "unknown_section": (est_append("[plotting]\ndpi = 300"), "plotting"),
    "driver_unknown": (est('driver = "flexion"', 'driver = "omega"'), "omega"),
    "reference_both": (est("[reference]", f'[reference]\ntable = "{PARAMS_CSV}"'), "reference"),
    "reference_missing": (est(f'motion = "{ROOT}/data/ciszkiewicz2014_reference20.csv"', ""), "reference"),
    "reference_no_file": (est("ciszkiewicz2014_reference20.csv", "nothing.csv"), "nothing.csv"),
    "offset_unknown": (est("[reference]", '[reference]\ntranslation_offset = "maybe"'), "translation_offset"),
    "offset_bound_negative": (est("[reference]", "[reference]\noffset_bound_mm = -4"), "offset_bound_mm"),
    "solver_tol_zero": (est("tol = 1e-12", "tol = 0.0"), "tol"),
    "solver_tol_negative": (est("tol = 1e-12", "tol = -1e-3"), "tol"),
    "solver_constr_viol_zero": (est("tol = 1e-12", "tol = 1e-12\nconstr_viol_tol = 0.0"), "constr_viol_tol"),
    "solver_max_iter_negative": (est("max_iter = 500", "max_iter = -1"), "max_iter"),
    "solver_max_iter_fraction": (est("max_iter = 500", "max_iter = 2.5"), "max_iter"),
    "solver_max_iter_huge": (est("max_iter = 500", "max_iter = 1e30"), "max_iter"),
    "solver_hessian_unknown": (est("tol = 1e-12", 'tol = 1e-12\nhessian = "bfgs"'), "hessian"),
    "solver_print_level": (est("tol = 1e-12", "tol = 1e-12\nprint_level = 40"), "print_level"),
    "solver_unknown_option": (est("tol = 1e-12", 'tol = 1e-12\nlinear_solver = "ma57"'), "linear_solver"),
    "multistart_negative": (est_append("[multistart]\nstarts = -2"), "starts"),
    "multistart_spread": (est_append("[multistart]\nstarts = 1\nspread = 3"), "spread"),
    "multistart_fraction": (est_append("[multistart]\nstarts = 1.5"), "starts"),
    "compare_no_column": (est('column = "estimated20_mm"', 'column = "estimated99_mm"'), "estimated99_mm"),
    "compare_missing_file": (est("ciszkiewicz2014_parameters.csv", "none.csv"), "none.csv"),
    "duplicate_key": (est('driver = "flexion"', 'driver = "flexion"\ndriver = "flexion"'), "TOML"),
}
for _name, (_content, _exp) in PROBLEM_DAMAGE.items():
    case(f"problem_solve_{_name}", "solve", "problem.toml", _exp)(_solve(_content))

for _name in ("binary", "flexion_empty", "weights_all_zero", "free_unknown", "plus_minus_zero"):
    _content, _exp = PROBLEM_DAMAGE[_name]
    case(f"problem_sensitivity_{_name}", "sensitivity", "problem.toml", _exp)(
        lambda t, _c=_content: ["sensitivity", put(t, "problem.toml", _c), "--out", str(t / "s")])

# a reference motion damaged the way the issue found it (NaN in an angle column, +5 deg in beta,
# a rotation scaled by 5) and a reference table with NaN
for _name in ("nan_beta_with_rotation", "beta_plus_5deg", "rotation_scaled_5", "binary"):
    _content, _exp = MOTION_DAMAGE[_name]

    def _build(tmp, _c=_content):
        put(tmp, "ref.csv", _c)
        return _solve(est("ciszkiewicz2014_reference20.csv", "ref.csv").replace(f"{ROOT}/data/ref.csv",
                                                                                  str(tmp / "ref.csv")))(tmp)

    case(f"problem_reference_{_name}", "solve", "ref.csv", _exp)(_build)

def _translations_scaled(factor: float) -> str:
    """The reference CSV with every px, py, pz multiplied by ``factor`` (metres typed as millimetres)."""
    text = REF
    for row in range(len(REF_LINES) - REF_HEADER - 1):
        for c in ("px_mm", "py_mm", "pz_mm"):
            v = float(text.splitlines()[REF_HEADER + 1 + row].split(",")[COLS.index(c)])
            text = set_cell(row, c, repr(v * factor), text)
    return text


def _build_m_as_mm(tmp):
    put(tmp, "ref.csv", _translations_scaled(1000.0))
    return _solve(est("ciszkiewicz2014_reference20.csv", "ref.csv").replace(f"{ROOT}/data/ref.csv",
                                                                              str(tmp / "ref.csv")))(tmp)


# a knee reference whose translations are 1000 times too long is not a knee (it "solved" with 1.8 m RMS)
case("problem_reference_translations_x1000", "solve", "ref.csv", "a knee allows")(_build_m_as_mm)


for _cid, _b, _e in [
    ("delta_zero", lambda t: ["sensitivity", str(EST20), "--delta-mm", "0", "--out", str(t / "s")], "--delta-mm"),
    ("delta_negative", lambda t: ["sensitivity", str(EST20), "--delta-mm", "-1", "--out", str(t / "s")], "--delta-mm"),
    ("delta_nan", lambda t: ["sensitivity", str(EST20), "--delta-mm", "nan", "--out", str(t / "s")], "--delta-mm"),
    ("delta_huge", lambda t: ["sensitivity", str(EST20), "--delta-mm", "1e6", "--out", str(t / "s")], "--delta-mm"),
    ("not_estimation", lambda t: ["sensitivity", str(SYN), "--out", str(t / "s")], "estimation"),
    ("missing_file", lambda t: ["sensitivity", str(t / "no.toml"), "--out", str(t / "s")], "no.toml"),
]:
    case(f"sensitivity_{_cid}", "sensitivity", _e)(_b)


# ============================================================================ knee4dof problems and .sto files


def syn(old: str, new: str) -> str:
    text = SYN.read_text().replace('"../urdf/', f'"{ROOT}/urdf/')
    assert old in text, old
    return text.replace(old, new, 1)


K4 = {
    "poses_two": (syn("poses = 21", "poses = 2"), "poses"),
    "format_unknown": (syn('format = "synthetic"', 'format = "c3d"'), "format"),
    "bound_zero": (syn("bound_mm = 20.0", "bound_mm = 0.0"), "bound_mm"),
    "weight_zero": (syn("bound_mm = 20.0", "bound_mm = 20.0\nweight_per_mm = 0.0"), "weight_per_mm"),
    "closest_weights_zero": (syn("w_rot_per_deg = 1.0\nw_pos_per_mm = 1.0", "w_rot_per_deg = 0.0\nw_pos_per_mm = 0.0"),
                             "closest"),
    "mu_strategy": (syn('mu_strategy = "adaptive"', 'mu_strategy = "fast"'), "mu_strategy"),
    "femur_xyz_two": (syn("femur_xyz_mm = [120.0, -40.0, 310.0]", "femur_xyz_mm = [120.0, -40.0]"), "femur_xyz_mm"),
    "placement_method": (syn('method = "given"', 'method = "guess"'), "method"),
    "flexion_source": (syn('flexion = "theta1"', 'flexion = "knee"'), "flexion"),
    "not_rrpp": (syn("arredondo2019_rrpp_4sps.urdf", "ciszkiewicz2014_spherical.urdf"), "mechanism"),
    "tol_zero": (syn("tol = 1e-16", "tol = 0.0"), "tol"),
}
for _name, (_content, _exp) in K4.items():
    case(f"knee4dof_{_name}", "solve", "problem.toml", _exp)(_solve(_content))

STO_BODIES = ("femur_distal_r", "tibia_proximal_r")


def sto_text(n: int = 6, *, mm: bool = False, scale_row: int | None = None, nan_at: tuple | None = None,
             reflect_row: int | None = None, bottom_row: int | None = None) -> str:
    """A small .sto of two bodies: the tibia flexing about the femur's z axis 40 mm below it."""
    cols = ["time"] + [f"{b}_T{i}{j}" for b in STO_BODIES for i in range(1, 5) for j in range(1, 5)]
    rows = []
    for k in range(n):
        a = np.radians(5.0 * k)
        Tf = np.eye(4)
        Tf[:3, 3] = [0.1, 0.9, 0.05]
        Tt = np.eye(4)
        Tt[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
        Tt[:3, 3] = Tf[:3, 3] + [0.0, -0.04, 0.0]
        if mm:
            Tf[:3, 3] *= 1000
            Tt[:3, 3] *= 1000
        if scale_row == k:
            Tt[:3, :3] *= 5.0
        if reflect_row == k:
            Tt[:3, 2] *= -1
        if bottom_row == k:
            Tt[3, 2] = 0.5
        vals = [0.01 * k] + list(Tf.reshape(-1)) + list(Tt.reshape(-1))
        cells = [repr(float(v)) for v in vals]
        if nan_at is not None and nan_at[0] == k:
            cells[cols.index(nan_at[1])] = "nan"
        rows.append("\t".join(cells))
    head = f"nColumns={len(cols)}\nnRows={n}\nDataType=double\nversion=3\nendheader\n"
    return head + "\t".join(cols) + "\n" + "\n".join(rows) + "\n"


def sto_problem(tmp: Path, sto_content, fixed="femur_distal_r") -> list:
    sto = put(tmp, "motion.sto", sto_content)
    text = (ROOT / "problems" / "arredondo2019_mri.toml").read_text().replace('"../urdf/', f'"{ROOT}/urdf/')
    lines = []
    for ln in text.splitlines():
        if ln.startswith("file ="):
            ln = f'file = "{sto}"'
        if ln.startswith("fixed_body"):
            ln = f'fixed_body = "{fixed}"'
        lines.append(ln)
    return _solve("\n".join(lines) + "\n")(tmp)


STO = {
    "binary": (BINARY, "UTF-8"),
    "latin1": (sto_text().replace("DataType=double", "DataType=d\xf6uble").encode("latin-1"), "UTF-8"),
    "empty": ("", "endheader"),
    "no_endheader": (sto_text().replace("endheader\n", ""), "endheader"),
    "no_rows": (sto_text().split("endheader\n")[0] + "endheader\n", "column names"),
    "header_only": ("\n".join(sto_text().splitlines()[:6]) + "\n", "no data rows"),
    "nan_cell": (sto_text(nan_at=(2, "tibia_proximal_r_T11")), "tibia_proximal_r_T11"),
    "text_cell": (sto_text().replace("\n0.02\t", "\nabc\t", 1), "time"),
    "short_row": ("\n".join(sto_text().splitlines()[:-1] + [sto_text().splitlines()[-1].rsplit("\t", 3)[0]]) + "\n",
                  "values for"),
    "rotation_scaled_5": (sto_text(scale_row=3), "rigid"),
    "rotation_reflected": (sto_text(reflect_row=1), "rigid"),
    "millimetres": (sto_text(mm=True), "millimetres"),
    "body_unknown": (sto_text().replace("femur_distal_r", "thigh_r"), "femur_distal_r"),
    "bottom_row": (sto_text(bottom_row=2), "row 4"),
    "one_body_missing_column": (sto_text().replace("tibia_proximal_r_T23", "tibia_proximal_r_X23"), "tibia_proximal_r"),
}
for _name, (_content, _exp) in STO.items():
    case(f"sto_solve_{_name}", "solve", "motion.sto", _exp)(lambda t, _c=_content: sto_problem(t, _c))


# ============================================================================ camera and images (calibrate, track)

def good_camera() -> dict:
    return {"camera_matrix": [[1800.0, 0, 1032], [0, 1800.0, 772], [0, 0, 1]], "dist_coeffs": [0, 0, 0, 0, 0],
            "image_size": [2064, 1544], "rms_px": 0.2}


def camera_file(tmp: Path, **changes) -> str:
    d = good_camera()
    for k, v in changes.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v
    return put(tmp, "camera.json", json.dumps(d))


def png(tmp: Path, name="frame.png") -> str:
    import cv2

    p = tmp / name
    cv2.imwrite(str(p), np.full((60, 80), 200, np.uint8))
    return str(p)


def _track(cam, *opts, thigh="chess:9x6:10mm", shank="chess:7x4:10mm"):
    def build(t):
        c = cam(t) if callable(cam) else cam
        return ["track", png(t), "--camera", c, "--thigh", thigh, "--shank", shank, "--quiet", "--out", str(t / "o"),
                *opts]

    return build


for _cid, _b, _e in [
    ("camera_binary", _track(lambda t: put(t, "camera.json", BINARY)), "camera.json"),
    ("camera_not_json", _track(lambda t: put(t, "camera.json", "{camera_matrix: 1")), "camera.json"),
    ("camera_list", _track(lambda t: put(t, "camera.json", "[1, 2, 3]")), "camera.json"),
    ("camera_missing_key", _track(lambda t: camera_file(t, dist_coeffs=None)), "dist_coeffs"),
    ("camera_matrix_2x2", _track(lambda t: camera_file(t, camera_matrix=[[1, 0], [0, 1]])), "camera_matrix"),
    ("camera_matrix_text", _track(lambda t: camera_file(t, camera_matrix="identity")), "camera_matrix"),
    ("camera_matrix_nan", _track(lambda t: put(t, "camera.json", json.dumps(good_camera()).replace("1800.0", "NaN", 1))),
     "camera_matrix"),
    ("camera_focal_negative", _track(lambda t: camera_file(t, camera_matrix=[[-1800.0, 0, 1032], [0, 1800, 772],
                                                                            [0, 0, 1]])), "camera_matrix"),
    ("camera_bottom_row", _track(lambda t: camera_file(t, camera_matrix=[[1800.0, 0, 1032], [0, 1800, 772],
                                                                        [0, 3, 7]])), "camera_matrix"),
    ("camera_dist_four", _track(lambda t: camera_file(t, dist_coeffs=[0, 0, 0, 0])), "dist_coeffs"),
    ("camera_dist_text", _track(lambda t: camera_file(t, dist_coeffs=["a", 0, 0, 0, 0])), "dist_coeffs"),
    ("camera_size_zero", _track(lambda t: camera_file(t, image_size=[0, 0])), "image_size"),
    ("camera_size_text", _track(lambda t: camera_file(t, image_size="big")), "image_size"),
    ("camera_size_three", _track(lambda t: camera_file(t, image_size=[1, 2, 3])), "image_size"),
    ("camera_size_fraction", _track(lambda t: camera_file(t, image_size=[2064.5, 1544])), "image_size"),
    ("camera_size_number", _track(lambda t: camera_file(t, image_size=5)), "image_size"),
    ("camera_missing", _track(lambda t: str(t / "none.json")), "none.json"),
    ("fps_zero", _track(lambda t: camera_file(t), "--fps", "0"), "--fps"),
    ("fps_negative", _track(lambda t: camera_file(t), "--fps", "-10"), "--fps"),
    ("fps_nan", _track(lambda t: camera_file(t), "--fps", "nan"), "--fps"),
    ("same_boards", _track(lambda t: camera_file(t), thigh="chess:9x6:10mm", shank="chess:9x6:10mm"), "chess"),
    ("symmetric_board", _track(lambda t: camera_file(t), thigh="chess:8x6:10mm"), "8x6"),
    ("board_kind", _track(lambda t: camera_file(t), thigh="checker:9x6:10mm"), "checker"),
    ("board_square_negative", _track(lambda t: camera_file(t), shank="chess:7x4:-3mm"), "-3mm"),
    ("board_square_nan", _track(lambda t: camera_file(t), shank="chess:7x4:nanmm"), "nan"),
    ("board_size_text", _track(lambda t: camera_file(t), shank="chess:sevenxfour:10mm"), "sevenxfour"),
    ("board_unit", _track(lambda t: camera_file(t), shank="chess:7x4:10in"), "10in"),
    ("board_square_huge", _track(lambda t: camera_file(t), shank="chess:7x4:1e308mm"), "1e308mm"),
    ("board_square_tiny", _track(lambda t: camera_file(t), shank="chess:7x4:1e-9mm"), "1e-9mm"),
    ("board_too_many_corners", _track(lambda t: camera_file(t), shank="chess:99999x4:10mm"), "99999x4"),
    ("charuco_dict", _track(lambda t: camera_file(t), shank="charuco:7x5:10mm:7mm:9X9_1"), "9X9_1"),
    ("charuco_marker_big", _track(lambda t: camera_file(t), shank="charuco:7x5:10mm:12mm"), "marker"),
    ("charuco_id_text", _track(lambda t: camera_file(t), shank="charuco:7x5:10mm:7mm:4X4_50:x"), "FIRST_ID"),
    ("charuco_id_negative", _track(lambda t: camera_file(t), shank="charuco:7x5:10mm:7mm:4X4_50:-4"), "-4"),
    ("image_missing", lambda t: ["track", str(t / "none.png"), "--camera", camera_file(t), "--thigh", "chess:9x6:10mm",
                                 "--shank", "chess:7x4:10mm", "--quiet", "--out", str(t / "o")], "none.png"),
    ("image_garbage", lambda t: ["track", put(t, "bad.png", BINARY), "--camera", camera_file(t), "--thigh",
                                 "chess:9x6:10mm", "--shank", "chess:7x4:10mm", "--quiet", "--out", str(t / "o")],
     "bad.png"),
    ("empty_folder", lambda t: (t / "imgs").mkdir() or ["track", str(t / "imgs"), "--camera", camera_file(t),
                                                         "--thigh", "chess:9x6:10mm", "--shank", "chess:7x4:10mm",
                                                         "--quiet", "--out", str(t / "o")], "imgs"),
]:
    case(f"track_{_cid}", "track", _e)(_b)


def _cal(*opts, images=None):
    def build(t):
        imgs = images(t) if images else [png(t, f"c{k}.png") for k in range(3)]
        return ["calibrate", *imgs, "--out", str(t / "o"), *opts]

    return build


for _cid, _b, _e in [
    ("no_board", _cal(), "--board"),
    ("no_square", _cal("--board", "9x6"), "--square-mm"),
    ("square_zero", _cal("--board", "9x6", "--square-mm", "0"), "square"),
    ("square_negative", _cal("--board", "9x6", "--square-mm", "-25"), "square"),
    ("square_nan", _cal("--board", "9x6", "--square-mm", "nan"), "nan"),
    ("square_with_spec", _cal("--board", "chess:9x6:25mm", "--square-mm", "25"), "--square-mm"),
    ("board_small", _cal("--board", "2x2", "--square-mm", "25"), "2x2"),
    ("board_zero", _cal("--board", "0x6", "--square-mm", "25"), "0x6"),
    ("board_fields", _cal("--board", "chess:9x6:25mm:3"), "chess:9x6:25mm:3"),
    ("subpix_zero", _cal("--board", "9x6", "--square-mm", "25", "--subpix-window", "0"), "--subpix-window"),
    ("subpix_negative", _cal("--board", "9x6", "--square-mm", "25", "--subpix-window", "-2"), "--subpix-window"),
    ("images_garbage", _cal("--board", "9x6", "--square-mm", "25",
                            images=lambda t: [put(t, f"g{k}.png", BINARY) for k in range(3)]), "image"),
    ("images_blank", _cal("--board", "9x6", "--square-mm", "25"), "image"),
    ("image_missing", _cal("--board", "9x6", "--square-mm", "25", images=lambda t: [str(t / "none.jpg")]),
     "none.jpg"),
    ("text_as_image", _cal("--board", "9x6", "--square-mm", "25",
                           images=lambda t: [put(t, f"t{k}.jpg", "not a picture") for k in range(3)]), "image"),
]:
    case(f"calibrate_{_cid}", "calibrate", _e)(_b)


# ============================================================================ accuracy options


def _acc(*opts):
    return lambda t: ["accuracy", *opts]


for _cid, _b, _e in [
    ("operators_zero", _acc("--operators", "0"), "--operators"),
    ("operators_negative", _acc("--operators", "-1"), "--operators"),
    ("operators_one", _acc("--operators", "1"), "--operators"),
    ("repeats_zero", _acc("--repeats", "0"), "--repeats"),
    ("repeats_negative", _acc("--repeats", "-1"), "--repeats"),
    ("repeats_one", _acc("--repeats", "1"), "--repeats"),
    ("noise_negative", _acc("--noise", "-1"), "--noise"),
    ("noise_nan", _acc("--noise", "nan"), "--noise"),
    ("blur_negative", _acc("--blur-px", "-0.5"), "--blur-px"),
    ("blur_inf", _acc("--blur-px", "inf"), "--blur-px"),
    ("distance_zero", _acc("--distance-mm", "0"), "--distance-mm"),
    ("distance_negative", _acc("--distance-mm", "-650"), "--distance-mm"),
    ("distance_nan", _acc("--distance-mm", "nan"), "--distance-mm"),
    ("seed_negative", _acc("--seed", "-1"), "--seed"),
    ("operators_huge", _acc("--operators", "100000"), "--operators"),
]:
    case(f"accuracy_{_cid}", "accuracy", _e)(_b)


# ============================================================================ the runner


class Hang(Exception):
    pass


def _alarm(signum, frame):  # pragma: no cover - only when a case hangs
    raise Hang("the case ran for more than 60 s")


def run_case(c: Case, tmp: Path, capsys) -> tuple[int, str, str]:
    argv = c.build(tmp)
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(60)
    try:
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own refusals (exit 2) are clear too, but not ours
            code = exc.code
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("c", CASES, ids=[c.cid for c in CASES])
def test_damaged_input(c: Case, tmp_path, capsys):
    code, out, err = run_case(c, tmp_path, capsys)
    if c.ok is not None:
        assert code == 0, err
        c.ok(tmp_path, out)
        return
    assert_one_error_line(c.command, code, out, err, c.expect)


def test_corpus_size_and_spread():
    by_command = Counter(c.command for c in CASES)
    assert len(CASES) >= 150
    assert set(by_command) == {"sweep", "solve", "sensitivity", "centre", "show", "calibrate", "track", "analyze",
                               "accuracy"}
    assert len({c.cid for c in CASES}) == len(CASES)
