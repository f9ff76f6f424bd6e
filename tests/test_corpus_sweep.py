"""Damaged and adversarial inputs for ``kneeopt sweep``'s branch, circle and limits, each run through the CLI in-process.

A case is either refused (exit 1, one stderr line ``kneeopt sweep: error: ...`` naming what was wrong, after at
most kneeopt's own one-line warnings, no traceback) or valid (exit 0, and its answer checked). None may raise.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_one_error_line, assert_says

from kneeopt.cli import main

DATA = Path(__file__).resolve().parent / "data"
FOUR_BAR = DATA / "crossed_four_bar.urdf"
LIMITED = DATA / "crossed_four_bar_limited.urdf"
HINGE = DATA / "limited_hinge.urdf"
PLANAR = DATA / "planar_two_ligaments.urdf"
HINGE_TEXT = HINGE.read_text()
FOUR_BAR_TEXT = FOUR_BAR.read_text()


@dataclass
class Case:
    cid: str
    urdf: object  # a path, or (name, text) written into the test's folder
    args: list[str]
    expect: tuple[str, ...] = ()  # substrings of the error line; empty with ``ok``
    ok: object = None  # (out_dir, stdout) -> None for a valid input
    extra: list[str] = field(default_factory=list)


def rows(out: Path) -> tuple[list[str], np.ndarray]:
    lines = [ln.split(",") for ln in (out / "sweep.csv").read_text().splitlines() if not ln.startswith("#")]
    return lines[0], np.array([[float(x) for x in r] for r in lines[1:]])


def same_pose(a: np.ndarray, b: np.ndarray) -> bool:
    """Two sweep.csv rows (sample, driver, alpha, ...) are one pose: alpha to a whole turn, the rest equal."""
    turn = abs((a[2] - b[2] + 180.0) % 360.0 - 180.0)
    return bool(turn < 1e-9 and np.allclose(a[3:], b[3:], atol=1e-9))


def summary(out: Path) -> dict:
    return json.loads((out / "sweep.json").read_text())


def one_pose_at_both_ends(out: Path, stdout: str) -> None:
    head, table = rows(out)
    assert table[:, 1].tolist() == [-180.0, 180.0]
    assert same_pose(table[0], table[1])  # -180 and 180 deg: one pose


def start_at_the_driver(out: Path, stdout: str) -> None:
    s = summary(out)
    assert s["start_value_deg"] == pytest.approx(30.0, abs=1e-9) and s["assembly"] == "reference"
    assert s["start"] == "continuation" and s["samples_solved"] == 3


def turn_and_a_half(out: Path, stdout: str) -> None:
    head, table = rows(out)
    assert table[:, 1].tolist() == [200.0]  # the driver's own value, as asked (the pose of -160 deg)
    assert summary(out)["assembly"] == "reference"


def rigid(out: Path, stdout: str) -> None:
    """With tx held, the closures leave the tibia no motion: only the start's own value has a row, and the
    others are no real solution (not past a fold: there is none)."""
    s = summary(out)
    assert s["samples_solved"] == 1 and s["past_fold"] == [] and s["folds_deg"] == []
    assert s["unsolved_values_deg"] == [-180.0, -90.0, 90.0, 180.0]
    assert [e["kind"] for e in s["interval_ends"]] == ["rigid", "rigid"]
    assert "[0.00, 0.00] deg (the closures leave the mechanism no motion from the start pose)" in stdout


def planar_down_the_circle(out: Path, stdout: str) -> None:
    head, table = rows(out)
    assert table[:, 1].tolist() == list(np.arange(180.0, -181.0, -45.0))
    assert same_pose(table[0], table[-1])  # 180 and -180 deg: one pose
    assert summary(out)["rows_per_assembly"]["reference"] == 9


CASES = [
    Case("start_pose_unknown_joint", FOUR_BAR, ["--start-pose", "acl_tibial=10"],
         ("joint for --start-pose", "acl_tibial", "acl_tibia")),
    Case("start_pose_not_a_number", FOUR_BAR, ["--start-pose", "acl_tibia=ten"], ("--start-pose acl_tibia", "'ten'")),
    Case("start_pose_no_equals", FOUR_BAR, ["--start-pose", "acl_tibia"], ("--start-pose expects JOINT=VALUE",)),
    Case("start_pose_nan", FOUR_BAR, ["--start-pose", "acl_tibia=nan"], ("--start-pose acl_tibia", "not a finite")),
    Case("start_pose_twice", FOUR_BAR, ["--start-pose", "acl_tibia=10", "--start-pose", "acl_tibia=20"],
         ("--start-pose acl_tibia is given twice",)),
    Case("start_pose_outside_limit", HINGE, ["--driver", "flexion", "--start-pose", "knee=130"],
         ("--start-pose knee=130 deg", "outside the joint's limit [-5.72958, 114.592] deg")),
    Case("start_pose_of_a_held_joint", PLANAR, ["--driver", "rz", "--set", "tx=1", "--start-pose", "tx=2"],
         ("--start-pose tx", "held by --set")),
    Case("start_pose_that_does_not_close", LIMITED, ["--start-pose", "acl_femur=-150"],
         ("the start configuration does not assemble at its own acl_femur = -150 deg",)),
    Case("start_pose_at_the_driver", FOUR_BAR, ["--start-pose", "acl_femur=30", "--start", "-10", "--stop", "10",
                                                "--step", "10"], ok=start_at_the_driver),
    Case("value_past_the_circle", FOUR_BAR, ["--start", "181", "--stop", "181"],
         ("driver 'acl_femur' value 181 deg is outside its range [-180, 180] deg",)),
    Case("both_ends_of_the_circle", FOUR_BAR, ["--start", "-180", "--stop", "180", "--step", "360"],
         ok=one_pose_at_both_ends),
    Case("every_value_past_a_joints_limit", HINGE, ["--driver", "flexion", "--start", "150", "--stop", "160"],
         ("no real solution for driver 'flexion' anywhere in [150, 160] deg",
          "every value lies past the limit of joint knee at 114.592 deg")),
    Case("every_value_in_the_arc_that_does_not_close", LIMITED, ["--start", "-150", "--stop", "-140", "--step", "5"],
         ("anywhere in [-150, -140] deg", "every value lies past the fold at -131.771 deg")),
    Case("joint_driver_outside_its_limit", HINGE, ["--driver", "knee", "--start", "-10", "--stop", "0"],
         ("driver 'knee' value -10 deg is outside its range [-5.72958, 114.592] deg",)),
    Case("reference_past_a_joints_limit",
         ("late_hinge.urdf", HINGE_TEXT.replace('lower="-0.1"', 'lower="0.5"')), ["--driver", "flexion"],
         ("the reference pose, assembled at its own flexion = 0 deg, is past the limit of joint knee",)),
    Case("limit_upside_down", ("upside_down.urdf", HINGE_TEXT.replace('lower="-0.1" upper="2.0"',
                                                                       'lower="2.0" upper="-0.1"')),
         ["--driver", "flexion"], ("knee",)),
    Case("revolute_limit_beyond_a_turn", ("wide.urdf", FOUR_BAR_TEXT.replace(
        '<limit lower="-3.14159265358979" upper="3.14159265358979" effort="0" velocity="0"/>\n  </joint>\n  <joint '
        'name="acl_tibia"', '<limit lower="-4" upper="4" effort="0" velocity="0"/>\n  </joint>\n  <joint '
        'name="acl_tibia"')), ["--start", "200", "--stop", "200"], ok=turn_and_a_half),
    Case("planar_down_the_circle", PLANAR, ["--driver", "rz", "--start", "180", "--stop", "-180", "--step", "45"],
         ok=planar_down_the_circle),
    Case("held_until_rigid", PLANAR, ["--driver", "rz", "--set", "tx=0", "--start", "-180", "--stop", "180",
                                      "--step", "90"], ok=rigid),
    Case("zero_step", FOUR_BAR, ["--step", "0"], ("--step must be positive",)),
    Case("nan_start", FOUR_BAR, ["--start", "nan"], ("--start must be a finite number",)),
    Case("unknown_driver", FOUR_BAR, ["--driver", "pcl_femur"], ("pcl_femur", "acl_femur")),
]


def argv(case: Case, tmp: Path) -> list[str]:
    if isinstance(case.urdf, tuple):
        name, text = case.urdf
        urdf = tmp / name
        urdf.write_text(text)
    else:
        urdf = case.urdf
    given = dict(zip(case.args[::2], case.args[1::2]))
    base = {"--driver": "acl_femur", "--start": "-160", "--stop": "-160", "--step": "1"}
    out = ["sweep", str(urdf), "--out", str(tmp / "out"), "--no-figure"]
    for k, v in base.items():
        if k not in given:
            out += [k, v]
    return out + case.args


def test_corpus_has_enough_cases():
    assert len(CASES) >= 15 and len({c.cid for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[c.cid for c in CASES])
def test_sweep_corpus(case, tmp_path, capsys):
    code = main(argv(case, tmp_path))
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    if case.ok is not None:
        assert code == 0, cap.err
        case.ok(tmp_path / "out", cap.out)
        return
    line = assert_one_error_line("sweep", code, cap.out, cap.err)
    for words in case.expect:
        assert_says(line, words)  # the words, and the numbers to their last digit
    assert not (tmp_path / "out" / "sweep.csv").exists()
