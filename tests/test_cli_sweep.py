"""``kneeopt sweep``: the seed's numerical example end to end, its files, and its errors."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from helpers import ROOT, SPHERICAL_URDF, assert_says

from kneeopt.cli import main
from kneeopt.motion import Motion


def read_rows(path):
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    return list(csv.DictReader(lines))


def test_seed_example_end_to_end(tmp_path, capsys):
    out = tmp_path / "D"
    code = main(["sweep", str(SPHERICAL_URDF), "--driver", "delta", "--start", "60", "--stop", "60",
                 "--step", "1", "--out", str(out)])
    assert code == 0
    rows = read_rows(out / "sweep.csv")
    assert len(rows) == 1
    header = list(rows[0])
    expected = ["driver_deg", "alpha_deg", "beta_deg", "gamma_deg", "px_mm", "py_mm", "pz_mm", "closure_residual_mm",
                "B1_x_mm", "B1_y_mm", "B1_z_mm", "B2_x_mm", "B2_y_mm", "B2_z_mm", "A3f_x_mm", "A3f_y_mm", "A3f_z_mm"]
    assert header[1:1 + len(expected)] == expected
    r = {k: float(v) for k, v in rows[0].items()}
    # seed 000 section 2.5, to the 0.1 mm it prints
    assert np.allclose([r["B1_x_mm"], r["B1_y_mm"], r["B1_z_mm"]], [-9.0, 20.8, 3.5], atol=0.05)
    assert np.allclose([r["B2_x_mm"], r["B2_y_mm"], r["B2_z_mm"]], [2.6, 19.5, -1.2], atol=0.05)
    assert np.allclose([r["px_mm"], r["py_mm"], r["pz_mm"]], [-0.1, 20.4, -1.7], atol=0.1)
    assert r["closure_residual_mm"] < 1e-9
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["model"] == "ciszkiewicz2014_spherical"
    (lo, hi), = summary["feasible_intervals_deg"]
    assert 48.4 < lo < 48.6 and 80.9 < hi < 81.1
    assert (out / "sweep.png").stat().st_size > 10_000
    assert_says(capsys.readouterr().out, "feasible delta interval(s) [48.51, 81.01] deg")  # to 0.01 deg
    motion = Motion.from_csv(out / "sweep.csv")
    assert motion.fixed_frame == "tibia" and motion.moving_frame == "femur"
    assert motion.driver[0] == pytest.approx(np.radians(60))


def test_every_row_is_closed_and_infeasible_values_are_reported(tmp_path, capsys):
    out = tmp_path / "S"
    assert main(["sweep", str(SPHERICAL_URDF), "--driver", "delta", "--start", "40", "--stop", "90",
                 "--step", "0.5", "--out", str(out), "--no-figure"]) == 0
    rows = read_rows(out / "sweep.csv")
    res = np.array([float(r["closure_residual_mm"]) for r in rows])
    assert res.max() < 1e-9
    drv = np.array([float(r["driver_deg"]) for r in rows])
    assert drv.min() == pytest.approx(49.0) and drv.max() == pytest.approx(81.0)
    summary = json.loads((out / "sweep.json").read_text())
    assert len(summary["infeasible_values_deg"]) == 101 - len(rows)
    err = capsys.readouterr().err
    assert_says(err, "18 value(s) past the fold at 48.51 deg")  # to 0.01 deg
    assert_says(err, "18 value(s) past the fold at 81.01 deg")
    assert "no real solution at" not in err  # every value without a row is past a fold, none unsolved inside
    assert not (out / "sweep.png").exists()


def test_flexion_driver_and_descending_sweep(tmp_path):
    out = tmp_path / "F"
    assert main(["sweep", str(SPHERICAL_URDF), "--driver", "flexion", "--start", "60", "--stop", "30",
                 "--step", "5", "--out", str(out), "--no-figure"]) == 0
    rows = read_rows(out / "sweep.csv")
    alpha = np.array([float(r["alpha_deg"]) for r in rows])
    assert np.allclose(alpha, np.arange(60, 29, -5), atol=1e-9)


def _bad_urdf(tmp_path, old, new):
    p = tmp_path / "bad.urdf"
    text = SPHERICAL_URDF.read_text()
    assert old in text
    p.write_text(text.replace(old, new))
    return p


MALFORMED = [
    ("unknown link in a closure", 'link="femur" xyz="-0.0064', 'link="fibula" xyz="-0.0064', "link 'fibula' does not exist"),
    ("closure on a missing point", 'point2="B1" length', 'point2="B7" length', "point2='B7' is not a point"),
    ("non-numeric value", 'length="0.0366"', 'length="long"', "length='long' is not 1 number(s)"),
    ("spherical joint with an axis", '<child link="femur"/>', '<child link="femur"/><axis xyz="1 0 0"/>',
     "a spherical joint has no axis"),
]


@pytest.mark.parametrize("label,old,new,message", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_urdf_gives_one_line_and_exit_1(tmp_path, capsys, label, old, new, message):
    out = tmp_path / "O"
    code = main(["sweep", str(_bad_urdf(tmp_path, old, new)), "--driver", "delta", "--start", "60", "--stop", "60",
                 "--step", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert message in err and "bad.urdf" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("args,message", [
    (["--driver", "delta", "--start", "170", "--stop", "200"], "outside its range [0, 180] deg"),
    (["--driver", "theta", "--start", "60", "--stop", "60"], "unknown driver 'theta'; valid: delta, flexion, alpha"),
    (["--driver", "delta", "--start", "5", "--stop", "20"], "no real solution for driver 'delta' anywhere in [5, 20] deg"),
])
def test_driver_errors(tmp_path, capsys, args, message):
    out = tmp_path / "O"
    code = main(["sweep", str(SPHERICAL_URDF), *args, "--step", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and message in err
    if "no real solution" in message:  # the run failed: its report in failed/, nothing else
        assert sorted(p.name for p in out.iterdir()) == ["failed"]
    else:  # refused before any work: nothing written
        assert not out.exists()


def test_console_entry_point_exits_1_on_error(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "kneeopt", "sweep", str(tmp_path / "none.urdf"), "--driver", "delta",
                           "--start", "0", "--stop", "1", "--step", "1", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 1
    assert "cannot read file" in proc.stderr


FOUR_BAR = """<robot name="four_bar_with_spin">
  <link name="ground"/><link name="crank"/><link name="rocker"/><link name="flag"/>
  <joint name="crank_angle" type="revolute"><parent link="ground"/><child link="crank"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1"/></joint>
  <joint name="rocker_angle" type="revolute"><parent link="ground"/><child link="rocker"/>
    <origin xyz="0.04 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="spin" type="revolute"><parent link="rocker"/><child link="flag"/>
    <origin xyz="0 0.01 0"/><axis xyz="0 1 0"/></joint>
  <kneeopt fixed="ground" moving="flag">
    <point name="A" link="crank" xyz="0.01 0 0"/>
    <point name="B" link="rocker" xyz="0 0.03 0"/>
    <point name="F" link="flag" xyz="0.01 0 0"/>
    <closure name="coupler" type="distance" point1="A" point2="B" length="0.04"/>
  </kneeopt></robot>"""


def test_joints_no_equation_determines_stay_put_or_take_set_values(tmp_path):
    """A planar four-bar with a free spin on the rocker: the spin stays at 0 or at its --set value."""
    urdf = tmp_path / "fourbar.urdf"
    urdf.write_text(FOUR_BAR)
    for extra, spin in (([], 0.0), (["--set", "spin=30"], 30.0)):
        out = tmp_path / f"o{spin}"
        assert main(["sweep", str(urdf), "--driver", "crank_angle", "--start", "60", "--stop", "120", "--step", "10",
                     "--out", str(out), "--no-figure", *extra]) == 0
        rows = read_rows(out / "sweep.csv")
        assert len(rows) == 7
        # the flag point turns about the rocker's y axis by the spin angle: its height y stays 0.01 + ...
        F = np.array([[float(r[f"F_{a}_mm"]) for a in "xyz"] for r in rows])
        rocker_to_F = np.linalg.norm(F - [40.0, 0.0, 0.0], axis=1)
        assert np.allclose(rocker_to_F, np.hypot(10.0, 10.0), atol=1e-9)
        assert np.allclose(F[:, 2], -10.0 * np.sin(np.radians(spin)), atol=1e-9)
        summary = json.loads((out / "sweep.json").read_text())
        assert summary["held_joints"] == ({"spin": pytest.approx(30.0)} if spin else {})


def test_set_rejects_unknown_joints(tmp_path, capsys):
    urdf = tmp_path / "fourbar.urdf"
    urdf.write_text(FOUR_BAR)
    assert main(["sweep", str(urdf), "--driver", "crank_angle", "--start", "60", "--stop", "60", "--step", "1",
                 "--out", str(tmp_path / "o"), "--set", "twist=3"]) == 1
    assert "unknown joint for --set 'twist'; valid: crank_angle, rocker_angle, spin" in capsys.readouterr().err
