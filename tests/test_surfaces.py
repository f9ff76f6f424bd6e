"""Surfaces in a body frame: reading with the declared unit, refusals, the signed cartilage distance, and the
fits and the mechanism a subject's geometry gives where the answer is known (spheres on planes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import trimesh

from kneeopt.errors import DataError
from kneeopt.io.ligaments import Bundle, read_ligaments
from kneeopt.kinds.subject.anatomy import contact_regions, fit_compartment, isometric_fibre
from kneeopt.kinds.subject.mechanism import contacts_at_reference, subject_urdf
from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.model import parse_mechanism
from kneeopt.surfaces import ArticularGap, read_surface
from kneeopt.surfaces.contact import coal_distance
from kneeopt.surfaces.mesh import Surface


def _sphere_obj(tmp_path, centre_mm, radius_mm, name="ball.obj"):
    m = trimesh.creation.icosphere(subdivisions=3, radius=radius_mm)
    m.apply_translation(centre_mm)
    path = tmp_path / name
    lines = [f"v {x:.12f} {y:.12f} {z:.12f}" for x, y, z in m.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in m.faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_sphere_mesh_gives_its_radius_and_centre(tmp_path):
    from kneeopt.kinematics.fits import fit_sphere

    s = read_surface(_sphere_obj(tmp_path, (3.0, -41.0, 7.5), 21.0), "femur", "mm")
    assert s.closed and s.body == "femur"
    fit = fit_sphere(s.vertices)
    assert np.allclose(fit.center * 1e3, [3.0, -41.0, 7.5], atol=1e-6)  # mm
    assert abs(fit.radius * 1e3 - 21.0) < 1e-6


def test_a_mesh_in_another_unit_than_declared_is_refused_with_its_size(tmp_path):
    path = _sphere_obj(tmp_path, (0, 0, 0), 21.0)
    with pytest.raises(DataError, match=r"42,000 mm across.*in mm rather than m"):
        read_surface(path, "femur", "m")
    with pytest.raises(DataError, match="unit 'inch'"):
        read_surface(path, "femur", "inch")


@pytest.mark.parametrize("content, match", [
    (b"", "no triangles|not a readable"),
    (b"solid x\nendsolid x\n", "no triangles|not a readable"),
    (bytes(range(256)) * 3, "no triangles|not a readable"),
])
def test_damaged_or_empty_meshes_get_one_line_naming_the_file(tmp_path, content, match):
    path = tmp_path / "bad.stl"
    path.write_bytes(content)
    with pytest.raises(DataError, match=match) as err:
        read_surface(path, "tibia", "m")
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_a_non_finite_vertex_and_a_wrong_suffix_are_refused(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 10 0 0\nv nan 10 0\nv 0 0 10\nf 1 2 3\nf 1 2 4\n")
    with pytest.raises(DataError, match="not finite|no triangles"):
        read_surface(path, "tibia", "mm")
    other = tmp_path / "mesh.vtk"
    other.write_text("x")
    with pytest.raises(DataError, match=r"\.stl, \.obj, \.ply"):
        read_surface(other, "tibia", "mm")
    with pytest.raises(DataError, match="not found"):
        read_surface(tmp_path / "absent.stl", "tibia", "mm")


def _cap(centre, radius, n=40, below=0.35):
    """A spherical cap sheet [m]: the part of the sphere below its centre by more than (1 - below) radius."""
    th = np.linspace(np.pi * (1 - below), np.pi, n)  # polar angle from +y
    ph = np.linspace(0, 2 * np.pi, 2 * n, endpoint=False)
    T, P = np.meshgrid(th, ph, indexing="ij")
    pts = np.column_stack([np.sin(T).ravel() * np.cos(P).ravel(), np.cos(T).ravel(), np.sin(T).ravel() * np.sin(P).ravel()])
    pts = pts * radius + centre
    faces = []
    for i in range(n - 1):
        for j in range(2 * n):
            a, b = i * 2 * n + j, i * 2 * n + (j + 1) % (2 * n)
            c, d = a + 2 * n, b + 2 * n
            faces += [[a, b, c], [b, d, c]]  # normals out of the sphere (away from its centre)
    return pts, np.array(faces)


def _square(y, z0, half=0.02, n=30):
    u = np.linspace(-half, half, n)
    X, Z = np.meshgrid(u, u + z0, indexing="ij")
    pts = np.column_stack([X.ravel(), np.full(X.size, y), Z.ravel()])
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            faces += [[a, b, c], [b, d, c]]  # normal +y
    return pts, np.array(faces)


def _two_spheres_on_two_planes():
    cm, rm = np.array([0.002, 0.030, -0.022]), 0.030
    cl, rl = np.array([-0.001, 0.026, 0.024]), 0.026
    vm, fm = _cap(cm, rm)
    vl, fl = _cap(cl, rl)
    femur = Surface("femur_cartilage", "femur", np.vstack([vm, vl]), np.vstack([fm, fl + len(vm)]))
    pm, qm = _square(0.0, -0.022)
    pl, ql = _square(0.0, 0.024)
    tibia = Surface("tibia_cartilage", "tibia", np.vstack([pm, pl]), np.vstack([qm, ql + len(pm)]))
    return femur, tibia, (cm, rm), (cl, rl)


def test_signed_distance_of_spheres_above_planes_is_their_height():
    femur, tibia, (cm, rm), (cl, rl) = _two_spheres_on_two_planes()
    gap = ArticularGap(femur, tibia)
    for lift in (-0.0008, 0.0, 0.0015):
        T = np.eye(4)
        T[1, 3] = lift
        med, lat = gap.at(T)
        for g, (c, r) in ((med, (cm, rm)), (lat, (cl, rl))):
            plane = tibia.vertices[np.sign(tibia.vertices[:, 2]) == np.sign(c[2])]
            exact = (np.linalg.norm(plane - (c + [0, lift, 0]), axis=1) - r).min()  # to the sphere, radially
            # the caps' vertices are 0.85 mm apart: their tangent planes are within 4 um of the sphere
            assert g.distance == pytest.approx(exact, abs=4e-6)
        assert med.point[2] < 0 < lat.point[2]


def test_two_spheres_on_two_planes_give_the_mechanism_the_fit_says():
    femur, tibia, (cm, rm), (cl, rl) = _two_spheres_on_two_planes()
    gap = ArticularGap(femur, tibia)
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[1, 0, 3], poses[2, 0, 3] = 0.002, -0.002  # sliding on the planes
    fits = [fit_compartment(r) for r in contact_regions(gap, poses, 1.5e-3)]
    med, lat = fits
    assert np.allclose(med.centre, cm, atol=1e-9) and med.radius == pytest.approx(rm, abs=1e-9)
    assert np.allclose(lat.centre, cl, atol=1e-9) and lat.radius == pytest.approx(rl, abs=1e-9)
    for f in fits:
        assert np.allclose(f.normal, [0, 1, 0], atol=1e-12) and f.plane_rms < 1e-12
    fib = [Bundle(n, ("femur", "tibia"), np.array([pf, pt]), 0.03, 1.0)
           for n, pf, pt in (("ACLa", [-0.01, 0.02, 0.005], [0.012, -0.01, 0.0]),
                             ("PCLa", [0.01, 0.015, -0.008], [-0.02, -0.015, -0.003]),
                             ("MCLa", [0.0, 0.01, -0.045], [0.002, -0.06, -0.04]))]
    fibres = [isometric_fibre([b], poses[:1], "femur", "tibia") for b in fib]
    T_ref = np.eye(4)
    contacts = contacts_at_reference(fits, T_ref)
    assert [c.shift for c in contacts] == pytest.approx([0.0, 0.0], abs=1e-9)  # they touch at the reference
    mech = parse_mechanism(subject_urdf("synthetic", "femur", "tibia", "right", T_ref, contacts, fibres), "synthetic")
    solver = ClosedLoopSolver(mech)
    assert np.abs(solver.closure_residual(pin.neutral(mech.model))).max() < 1e-12  # the reference configuration
    assert {c.name for c in mech.closures} == {"medial", "lateral", "ACL", "PCL", "MCL"}


def test_ligament_csv_refusals(tmp_path):
    head = "bundle,point_index,point_type,body_frame,x_m,y_m,z_m,linear_stiffness_N_per_strain,slack_length_m\n"
    cases = {
        "mm.csv": head + "A1,1,P,/bodyset/femur,10,20,30,1,0.03\nA1,2,P,/bodyset/tibia,0,0,0,1,0.03\n",
        "one.csv": head + "A1,1,P,/bodyset/femur,0.01,0.02,0.03,1,0.03\n",
        "nan.csv": head + "A1,1,P,/bodyset/femur,nan,0,0,1,0.03\nA1,2,P,/bodyset/tibia,0,0,0,1,0.03\n",
        "cols.csv": "bundle,x_m\nA1,0\n",
        "text.csv": head + "A1,one,P,/bodyset/femur,0,0,0,1,0.03\n",
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(DataError) as err:
            read_ligaments(tmp_path / name)
        assert name in str(err.value)


@pytest.mark.shared_data
def test_her_cartilage_mri_and_ligaments_share_frames(shared_data):
    """Placed by the 60 MRI transforms, her femoral and tibial cartilage are 0.3-1.4 mm apart medially and
    overlap by at most 0.8 mm laterally (jam_geometry/README.md), and the distance agrees with coal's."""
    from kneeopt.io.sto import read_sto_motion

    g = shared_data / "jam_geometry"
    fc = read_surface(g / "lenhart2015-R-femur-cartilage.stl", "femur_distal_r", "m")
    tc = read_surface(g / "lenhart2015-R-tibia-cartilage.stl", "tibia_proximal_r", "m")
    with pytest.warns(UserWarning, match="nRows"):
        mri = read_sto_motion(shared_data / "jam" / "dynamic_mri_passive_body_transformations.sto",
                              "tibia_proximal_r", "femur_distal_r")
    dist, _ = ArticularGap(fc, tc).along(mri.poses)
    med, lat = dist[:, 0] * 1e3, dist[:, 1] * 1e3
    assert 0.25 < med.min() < 0.40 and 1.30 < med.max() < 1.50  # mm apart medially at every frame
    assert -0.85 < lat.min() < -0.75 and lat.max() < 0.40  # overlap at most 0.8 mm laterally
    halves = [(fc.submesh(fc.vertices[fc.faces].mean(1)[:, 2] < 0), tc.submesh(tc.vertices[tc.faces].mean(1)[:, 2] < 0))]
    for i in range(0, 60, 6):
        exact = coal_distance(*halves[0], mri.poses[i]) * 1e3
        assert abs(exact - med[i]) < 0.03  # mm: the tangent-plane query against coal's exact mesh distance


def test_a_subject_side_that_contradicts_her_bodies_is_refused(tmp_path):
    """A right knee's bodies (OpenSim's _r) declared a left knee would swap her compartments: refused at load."""
    from kneeopt.kinds.registry import ProblemFileError, load_problem

    text = (Path(__file__).resolve().parents[1] / "problems" / "jam_lenhart2015_subject.toml").read_text()
    (tmp_path / "p.toml").write_text(text.replace('side = "right"', 'side = "left"'))
    with pytest.raises(ProblemFileError, match=r"key 'side': 'left', but the bodies femur_distal_r and "
                                               r"tibia_proximal_r are those of a right knee"):
        load_problem(tmp_path / "p.toml")
    (tmp_path / "q.toml").write_text(text.replace('side = "right"\n', ""))
    assert load_problem(tmp_path / "q.toml").spec.side == "right"  # taken from the bodies
