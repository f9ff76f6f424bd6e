"""Output files and figures checked for what they hold, not only that they exist.

Each column and each plotted curve is compared with the same quantity computed another
way: Grood-Suntay angles pose by pose with :func:`kneeopt.geometry.grood_suntay_from_pose`,
points and lengths with Pinocchio's kinematics at the solved configurations.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from helpers import SPHERICAL_URDF

from kneeopt.geometry import grood_suntay_from_pose as grood_suntay
from kneeopt.geometry import inverse_pose
from kneeopt.io.sweep import write_sweep
from kneeopt.kinematics.state import Kinematics
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import parse_mechanism
from kneeopt.units import DEG, MM

ROOT = Path(__file__).resolve().parents[1]
E20 = ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"


def read_table(path) -> dict[str, np.ndarray]:
    """Columns of a kneeopt CSV (comment lines skipped) as float arrays."""
    lines = [ln for ln in Path(path).read_text().splitlines() if not ln.startswith("#")]
    rows = list(csv.reader(io.StringIO("\n".join(lines))))
    head, body = rows[0], rows[1:]
    return {h: np.array([float(r[k]) for r in body]) for k, h in enumerate(head)}


def gs_by_pose(poses) -> np.ndarray:
    """(n, 6) alpha, beta, gamma [deg] and px, py, pz [mm], one pose at a time."""
    out = []
    for T in poses:
        g = grood_suntay(T)
        out.append([g.alpha / DEG, g.beta / DEG, g.gamma / DEG, *(g.p / MM)])
    return np.array(out)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    text = SPHERICAL_URDF.read_text().replace("</kneeopt>", '<probe name="acl" point1="A1" point2="B1"/></kneeopt>')
    mech = parse_mechanism(text, "knee_with_probe")
    values = np.arange(0, 91, 10) * DEG
    res = sweep(mech, "flexion", values)
    out = tmp_path_factory.mktemp("sweep")
    files = write_sweep(res, out)
    return mech, values, res, read_table(files["csv"]), json.loads(files["json"].read_text())


def test_sweep_csv_columns_hold_the_solved_motion(swept):
    mech, values, res, table, _ = swept
    assert res.feasible.all()
    kin = Kinematics(mech)
    poses = np.array([kin.update(q, False).relative_pose() for q in res.q])
    gs = gs_by_pose(poses)
    np.testing.assert_allclose(table["driver_deg"], values / DEG, atol=1e-9)
    for k, c in enumerate(("alpha_deg", "beta_deg", "gamma_deg", "px_mm", "py_mm", "pz_mm")):
        np.testing.assert_allclose(table[c], gs[:, k], atol=1e-9, err_msg=c)
    np.testing.assert_allclose(table["alpha_deg"], values / DEG, atol=1e-9)  # the driver is alpha itself
    # probe length and moving points, in mm in the fixed frame
    L = [np.linalg.norm(kin.update(q, False).position("A1") - kin.position("B1")) / MM for q in res.q]
    np.testing.assert_allclose(table["acl_length_mm"], L, atol=1e-9)
    for p in mech.points_on(mech.moving_link):
        xyz = np.array([(inverse_pose(kin.update(q, False).placement(mech.fixed_link)) @ np.append(kin.position(p.name), 1))[:3]
                        for q in res.q]) / MM
        for k, ax in enumerate("xyz"):
            np.testing.assert_allclose(table[f"{p.name}_{ax}_mm"], xyz[:, k], atol=1e-9)
    assert np.all(table["closure_residual_mm"] >= 0) and np.all(table["closure_residual_mm"] < 1e-9)
    np.testing.assert_allclose(table["closure_residual_mm"], res.residual / MM, rtol=1e-6, atol=1e-15)
    # the rotation columns read back to the same poses
    R = np.column_stack([table[f"r{i}{j}"] for i in range(1, 4) for j in range(1, 4)]).reshape(-1, 3, 3)
    np.testing.assert_allclose(R, poses[:, :3, :3], atol=1e-15)


def test_sweep_json_summary_in_display_units(swept):
    mech, values, res, table, summary = swept
    assert summary["driver_unit"] == "deg" and summary["samples_requested"] == len(values)
    assert summary["samples_solved"] == int(res.feasible.sum())
    assert summary["max_closure_residual_mm"] == pytest.approx(res.residual.max() / MM, rel=1e-12)
    assert summary["newton_iterations"] == int(np.sum(res.iterations))
    (lo, hi), = summary["feasible_intervals_deg"]
    (lo_si, hi_si), = res.intervals
    assert lo == pytest.approx(lo_si / DEG, abs=1e-12) and hi == pytest.approx(hi_si / DEG, abs=1e-12)
    assert lo <= 0.0 and hi >= 90.0


@pytest.fixture(scope="module")
def estimated(tmp_path_factory):
    from kneeopt.kinds.estimation import load_estimation, solve_estimation, write_estimation

    spec = load_estimation(E20)
    res = solve_estimation(spec)
    out = tmp_path_factory.mktemp("estimation")
    write_estimation(res, out)
    return spec, res, out


def test_estimation_motion_csv_reference_columns(estimated):
    spec, res, out = estimated
    assert res.solution.success
    table = read_table(out / "motion.csv")
    ref = gs_by_pose(spec.reference.poses)
    fit = gs_by_pose(res.fitted_motion.poses)
    for k, c in enumerate(("alpha_deg", "beta_deg", "gamma_deg", "px_mm", "py_mm", "pz_mm")):
        np.testing.assert_allclose(table[f"reference_{c}"], ref[:, k], atol=1e-9, err_msg=c)
        np.testing.assert_allclose(table[c], fit[:, k], atol=1e-9, err_msg=c)
    # the fit reproduces the reference, so each model column is close to its reference column
    assert np.abs(table["gamma_deg"] - table["reference_gamma_deg"]).max() < 1e-4
    result = json.loads((out / "result.json").read_text())
    for name, v in result["parameters"].items():
        assert v == pytest.approx(res.parameters_mm[name])


def test_figures_plot_the_motion_they_are_given(swept):
    from kneeopt.viz.figures import plot_grood_suntay, plot_motion_components

    mech, values, res, table, _ = swept
    gs = gs_by_pose(res.motion.poses)
    fig = plot_grood_suntay({"model": res.motion})
    axes = fig.axes
    for ax, col in zip([axes[0], axes[1], axes[3], axes[4], axes[5]], (1, 2, 3, 4, 5)):
        line = ax.get_lines()[0]
        np.testing.assert_allclose(line.get_xdata(), gs[:, 0], atol=1e-9)
        np.testing.assert_allclose(line.get_ydata(), gs[:, col], atol=1e-9)
    np.testing.assert_allclose(axes[2].get_lines()[0].get_ydata(), gs[:, 0], atol=1e-9)
    np.testing.assert_allclose(axes[2].get_lines()[0].get_xdata(), values / DEG, atol=1e-9)
    assert "[deg]" in axes[1].get_ylabel() and "[mm]" in axes[3].get_ylabel()
    fig2 = plot_motion_components(res.motion)
    a1, a2 = fig2.axes[:2]
    for k in range(3):
        np.testing.assert_allclose(a1.get_lines()[k].get_ydata(), gs[:, k], atol=1e-9)
        np.testing.assert_allclose(a2.get_lines()[k].get_ydata(), gs[:, 3 + k], atol=1e-9)
    import matplotlib.pyplot as plt

    plt.close(fig)
    plt.close(fig2)


def test_ligament_and_pose_error_figures_hold_their_data(rng):
    import matplotlib.pyplot as plt
    import pinocchio as pin

    from kneeopt.viz.figures import plot_ligament_errors, plot_ligament_lengths, plot_pose_errors

    x = np.linspace(0, 90, 7) * DEG
    L = {"ACL": 0.03 + 0.002 * np.sin(x), "PCL": 0.035 - 0.001 * x}
    P = {"ACL": L["ACL"] + 0.5 * MM, "PCL": L["PCL"] - np.linspace(0, 2, 7) * MM}
    fig = plot_ligament_lengths(x, L, P)
    for ax, name in zip(fig.axes, ("ACL", "PCL")):
        pres, obt = ax.get_lines()
        np.testing.assert_allclose(obt.get_xdata(), x / DEG)
        np.testing.assert_allclose(obt.get_ydata(), L[name] / MM)
        np.testing.assert_allclose(pres.get_ydata(), P[name] / MM)
    plt.close(fig)
    fig = plot_ligament_errors(x, L, P)
    for ax, name in zip(fig.axes, ("ACL", "PCL")):
        e = (L[name] - P[name]) / MM
        np.testing.assert_allclose(ax.get_lines()[-1].get_ydata(), e, atol=1e-12)
        assert f"rms {np.sqrt(np.mean(e * e)):.3g} mm" in ax.get_title()
        assert f"max {np.abs(e).max():.3g} mm" in ax.get_title()
    plt.close(fig)
    goal = np.array([pin.SE3.Random().homogeneous for _ in range(5)])
    reached = goal.copy()
    turns = rng.uniform(0.5, 3.0, 5) * DEG
    for i in range(5):
        reached[i, :3, :3] = goal[i, :3, :3] @ pin.exp3(np.array([0.0, 0.0, turns[i]]))  # about z: x and y axes turn
        reached[i, :3, 3] += np.array([0.0, 3.0, 4.0]) * MM * (i + 1) / 5
    fig = plot_pose_errors(goal, reached)
    a1, a2 = fig.axes[:2]
    np.testing.assert_allclose(a1.get_lines()[0].get_ydata(), turns / DEG, atol=1e-6)  # x axis
    np.testing.assert_allclose(a1.get_lines()[1].get_ydata(), turns / DEG, atol=1e-6)  # y axis
    np.testing.assert_allclose(a1.get_lines()[2].get_ydata(), 0.0, atol=1e-6)  # z axis unchanged
    np.testing.assert_allclose(a2.get_lines()[0].get_ydata(), 5.0 * np.arange(1, 6) / 5, atol=1e-9)
    np.testing.assert_allclose(a2.get_lines()[0].get_xdata(), np.arange(1, 6))
    plt.close(fig)
