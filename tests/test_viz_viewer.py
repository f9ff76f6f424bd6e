"""The Viewer, the in-memory scene, the static HTML and ``kneeopt show``."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from helpers import assert_says

from kneeopt.cli import main
from kneeopt.geometry import inverse_pose
from kneeopt.kinematics.state import Kinematics
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import load_mechanism
from kneeopt.motion import Motion
from kneeopt.units import DEG
from kneeopt.viz.placements import placements_from_motion
from kneeopt.viz.scene import SceneRecorder
from kneeopt.viz.viewer import Viewer, _decompose, _segment_matrix, strain_colour

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"


@pytest.fixture(scope="module")
def mech():
    return load_mechanism(URDF)


@pytest.fixture(scope="module")
def knee_sweep(mech):
    return sweep(mech, "delta", np.linspace(50, 80, 13) * DEG, find_intervals=False)


@pytest.fixture(scope="module")
def sweep_csv(knee_sweep, tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "sweep.csv"
    knee_sweep.motion.to_csv(path)
    return path


def test_segment_matrix_maps_unit_cylinder_onto_segment(rng):
    for _ in range(5):
        p1, p2 = rng.normal(size=3), rng.normal(size=3)
        T = _segment_matrix(p1, p2)
        assert np.allclose(T[:3, :3] @ [0, 0.5, 0] + T[:3, 3], p2)
        assert np.allclose(T[:3, :3] @ [0, -0.5, 0] + T[:3, 3], p1)
        pos, quat, scale = _decompose(T)
        q = pin.Quaternion(quat[3], *quat[:3])  # w, x, y, z
        assert np.allclose(q.toRotationMatrix() @ np.diag(scale), T[:3, :3])
        assert scale[1] == pytest.approx(np.linalg.norm(p2 - p1))


def test_strain_colour():
    assert strain_colour(0.0) == pytest.approx((0.8, 0.8, 0.8))
    r, g, b = strain_colour(0.2)
    assert r > 0.8 and b < 0.2  # longer: red, saturated beyond the range
    r, g, b = strain_colour(-0.05)
    assert b > r  # shorter: blue


def test_recorder_keeps_latest_state():
    import meshcat.geometry as g
    from meshcat.commands import Delete, SetObject, SetProperty, SetTransform
    from meshcat.path import Path as MPath

    rec = SceneRecorder()
    p = MPath(("a", "b"))
    rec.send(SetObject(g.Box([1, 1, 1]), path=p))
    rec.send(SetProperty("visible", False, p))
    rec.send(SetObject(g.Sphere(1.0), path=p))  # replaces the object and clears its properties
    rec.send(SetTransform(np.eye(4), MPath(("a",))))
    kinds = [c[0] for c in rec.commands()]
    assert kinds == ["set_transform", "set_object"]
    rec.send(Delete(MPath(("a",))))
    assert rec.commands() == []


def test_static_html_is_self_contained(mech):
    html = Viewer(mech).static_html()
    assert "MeshCat.Viewer" in html and "handle_command_bytearray" in html
    assert not re.search(r"<script[^>]+src=", html) and not re.search(r"<link[^>]+href=", html)
    n = int(re.search(r"var commands = (\[.*?\]);", html, re.S).group(1).count(",")) + 1
    assert n > 20


def test_still_viewer_places_points_where_pinocchio_does(mech):
    v = Viewer(mech)
    assert v.placements.source == "configuration"
    q = v._default_q()
    kin = Kinematics(mech).update(q, jacobians=False)
    for name, P in v._world_points().items():
        assert np.allclose(P[0], kin.position(name), atol=1e-12)
    # the default configuration is assembled: the SS links have their lengths
    assert v.lengths["d11"][0] == pytest.approx(mech.value("d11"), abs=1e-12)


def test_motion_from_sweep_is_solved_and_matches(mech, knee_sweep, sweep_csv):
    motion = Motion.from_csv(sweep_csv)
    pl = placements_from_motion(mech, motion)
    assert pl.source == "solved" and len(pl) == len(knee_sweep.motion)
    pos, ang = pl.target_error()
    assert pos < 1e-9 and ang < 1e-7
    v = Viewer(mech, motion=motion)
    assert any("ghost frame" in n for n in v.notes)
    assert set(v._animated) >= {"/kneeopt/bodies/femur", "/kneeopt/links/d11", "/kneeopt/target_frame"}
    # the links keep their lengths along the whole motion
    assert np.allclose(v.lengths["d22"], mech.value("d22"), atol=1e-10)


def test_motion_placed_by_poses(mech, knee_sweep):
    m = knee_sweep.motion
    pl = placements_from_motion(mech, m, solve=False)
    assert pl.source == "poses"
    rel = np.einsum("nij,njk->nik", inverse_pose(pl.links["tibia"]), pl.links["femur"])
    assert np.allclose(rel, m.poses)
    # a motion seen from the other body is turned around
    pl2 = placements_from_motion(mech, m.inverse(), solve=False)
    assert np.allclose(pl2.reached, m.poses)


def test_unknown_driver_falls_back_to_poses(mech, knee_sweep):
    m = knee_sweep.motion
    m2 = Motion(m.poses, m.driver, "nonsense", "rad", m.fixed_frame, m.moving_frame)
    pl = placements_from_motion(mech, m2)
    assert pl.source == "poses"
    assert any("unknown driver 'nonsense'" in n for n in pl.notes)


def test_extras_and_camera(mech, knee_sweep):
    from kneeopt.kinematics.centre import joint_centre

    v = Viewer(mech, motion=knee_sweep.motion)
    c = joint_centre(knee_sweep.motion)
    v.add_screw_axes(c.axes_fixed.points, c.axes_fixed.directions, c.axes_fixed.angles, c.fixed.point)
    v.add_points_paths()
    v.add_workspace_frames(knee_sweep.motion)
    html = v.static_html()
    assert len(html) > 100_000
    paths = {c[1] for c in v.scene.commands()}
    assert {"/kneeopt/screw/axes", "/kneeopt/screw/centre", "/kneeopt/paths/path_B1",
            "/kneeopt/workspace/x", "/Cameras/default/rotated"} <= paths
    assert 1e-3 <= v.grid_cell <= 1e-2  # a knee: millimetre grid cells


def test_cli_writes_html(sweep_csv, tmp_path, capsys):
    out = tmp_path / "knee.html"
    assert main(["show", str(URDF), "--motion", str(sweep_csv), "--screw-axes", "--html", str(out)]) == 0
    text = capsys.readouterr().out
    assert_says(text, "joint centre from 12 screw axes: (-3.600, 17.000, -9.300) mm")  # to 1e-3 mm
    assert out.stat().st_size > 100_000
    assert not list(tmp_path.glob(".*.tmp"))


def test_cli_broken_urdf_is_one_line_error(tmp_path, capsys):
    bad = tmp_path / "broken.urdf"
    bad.write_text('<robot name="x"><link name="a"/><link name="b"/>'
                   '<joint name="j" type="hinge"><parent link="a"/><child link="b"/></joint></robot>')
    assert main(["show", str(bad), "--html", str(tmp_path / "x.html")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "broken.urdf" in err and "joint type 'hinge' is not supported; valid:" in err
    assert not (tmp_path / "x.html").exists()


def test_cli_extras_need_motion(capsys):
    assert main(["show", str(URDF), "--screw-axes", "--html", "x.html"]) == 1
    assert "need --motion" in capsys.readouterr().err


def test_serve_on_meshcat_server(mech):
    """The scene replays on meshcat's own server; the server is stopped by its process id."""
    v = Viewer(mech)
    try:
        url = v.serve()
        assert url.startswith("http://127.0.0.1:") or url.startswith("http://localhost:")
        html = v.visualizer.static_html()  # the server's own export holds our objects
        assert html.count("data:application/octet-binary;base64,") >= len(v.scene.commands())
    finally:
        proc = getattr(getattr(v, "visualizer", None), "window", None)
        proc = getattr(proc, "server_proc", None)
        if proc is not None:
            proc.kill()
            proc.wait(timeout=10)


def test_a_driver_does_not_determine_a_four_dof_knee():
    """The 4-DoF knee driven by flexion alone would leave three coordinates at rest: its motion is
    drawn from the poses, with a note saying why."""
    from kneeopt.geometry import grood_suntay_from_poses
    from kneeopt.kinds.knee4dof.dh import rrpp_poses

    knee = load_mechanism(ROOT / "urdf" / "arredondo2019_rrpp_4sps.urdf")
    q = np.column_stack([np.linspace(0.1, 0.6, 6), np.linspace(0.0, 0.1, 6), np.linspace(0, 0.004, 6),
                         np.zeros(6)])
    T = rrpp_poses(q, knee.value("theta1_origin_y"))
    m = Motion(T, grood_suntay_from_poses(T)[:, 0], "flexion", "rad", "femur", "tibia")
    pl = placements_from_motion(knee, m)
    assert pl.source == "poses"
    assert any("4 degrees of freedom" in n for n in pl.notes)


class _FakeServer:
    """A stand-in for the meshcat server process that prints ``lines`` and then ends."""

    def __init__(self, lines):
        import io

        self.stdout = io.BytesIO("".join(f"{line}\n" for line in lines).encode())

    def poll(self):
        return 0 if self.stdout.tell() == len(self.stdout.getvalue()) else None

    def kill(self):
        pass

    def wait(self):
        return 0


def test_meshcat_server_is_used_only_once_its_zeromq_address_is_known(monkeypatch):
    """A server that names its web page but not its ZeroMQ address is an error, not a None address (with which
    meshcat would start a server of its own, listening on every network interface); the two lines may come in
    either order."""
    import subprocess

    from kneeopt.errors import KneeoptError
    from kneeopt.viz import viewer

    started = []

    def fake(lines):
        def popen(*args, **kwargs):
            started.append(_FakeServer(lines))
            return started[-1]
        return popen

    monkeypatch.setattr(subprocess, "Popen", fake(["web_url=http://127.0.0.1:7000/static/"]))
    with pytest.raises(KneeoptError, match="did not start"):
        viewer._start_meshcat_server("127.0.0.1", timeout_s=5.0)
    monkeypatch.setattr(subprocess, "Popen", fake(["web_url=http://127.0.0.1:7000/static/", "zmq_url=tcp://127.0.0.1:6000"]))
    proc, zmq_url = viewer._start_meshcat_server("127.0.0.1", timeout_s=5.0)
    assert proc is started[-1] and zmq_url == "tcp://127.0.0.1:6000"
