"""The closed-form vector method for the spherical knee (seed 000, Eq. 2.1-2.9).

An implementation independent of Pinocchio and of the solver, used as the
reference they are tested against. Vectorised over the input angle delta.
Lengths in metres, angles in radians.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from ..geometry.rotations import FloatArray
from ..model.mechanism import Mechanism


class SphericalKneeGeometry(NamedTuple):
    """The 20 parameters of seed 000 section 2.4 (SI): tibia points a1, a2, a3, femur points
    b1f, b2f, a3f (each (3,)), ligament lengths d11, d22."""

    a1: FloatArray
    a2: FloatArray
    a3: FloatArray
    b1f: FloatArray
    b2f: FloatArray
    a3f: FloatArray
    d11: float
    d22: float

    @classmethod
    def from_mechanism(cls, mech: Mechanism, points: Sequence[str] = ("A1", "A2", "A3", "B1", "B2", "A3f"),
                       links: Sequence[str] = ("d11", "d22")) -> SphericalKneeGeometry:
        p = [mech.point_xyz(n) for n in points]
        d = [mech.value(mech.closure(n).length) for n in links]
        # six points then two lengths, unpacked into the fields in order (a list of mixed types)
        fields: list[Any] = [*p, *d]
        return cls(*fields)


class VectorMethodResult(NamedTuple):
    """Arrays over n input angles: ``b1``, ``b2`` (n, 3) [m] in the tibia frame, ``R`` (n, 3, 3),
    ``p`` (n, 3) [m] (the femur pose in the tibia frame by Horn, Eq. 2.10-2.15), and ``valid`` (n,):
    False where a discriminant D_k is negative (no real solution)."""

    b1: FloatArray
    b2: FloatArray
    R: FloatArray
    p: FloatArray
    valid: npt.NDArray[np.bool_]


def _unit(v: FloatArray) -> FloatArray:
    u: FloatArray = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return u


def _third_unit_vector(ei: FloatArray, ej: FloatArray, cik: FloatArray | np.floating[Any], cjk: FloatArray | np.floating[Any],
                       sign: float) -> tuple[FloatArray, FloatArray]:
    """Eq. 2.1: the unit vector e_k with e_i.e_k = c_ik, e_j.e_k = c_jk (arrays (n, 3) and (n,))."""
    cij = np.sum(ei * ej, axis=-1)
    D = 1.0 - cij**2 - cik**2 - cjk**2 + 2.0 * cij * cik * cjk
    root = np.sqrt(np.where(D >= 0, D, np.nan))
    ek: FloatArray = ((cik - cij * cjk)[:, None] * ei + (cjk - cij * cik)[:, None] * ej
          + sign * root[:, None] * np.cross(ei, ej)) / (1.0 - cij**2)[:, None]
    return ek, D


def vector_method(geom: SphericalKneeGeometry, delta: npt.ArrayLike,
                  signs: tuple[float, float] = (1, 1)) -> VectorMethodResult:
    """Positions of B1 and B2 and the femur pose for input angles ``delta`` [rad] (n,).

    ``signs`` chooses the sign before the square root of Eq. 2.1 in the first tetrahedron
    (for d11, Eq. 2.2-2.5) and in the second (for b12, Eq. 2.6-2.9).
    """
    g = geom
    delta_: FloatArray = np.atleast_1d(np.asarray(delta, dtype=float))
    n = delta_.shape[0]
    a12 = g.a2 - g.a1
    a13 = g.a3 - g.a1
    d13_len = np.linalg.norm(g.b1f - g.a3f)  # |B1 A3| is fixed on the femur
    d23_len = np.linalg.norm(g.b2f - g.a3f)
    b12_len = np.linalg.norm(g.b2f - g.b1f)
    a13_len = np.linalg.norm(a13)
    # first tetrahedron (Fig. 2a): d11 unit vector from a12 (Eq. 2.3) and a13 (Eq. 2.2)
    ei = np.tile(_unit(a12), (n, 1))
    ej = np.tile(_unit(a13), (n, 1))
    c13 = (g.d11**2 + a13_len**2 - d13_len**2) / (2.0 * g.d11 * a13_len)
    d11u, D1 = _third_unit_vector(ei, ej, np.cos(delta_), np.full(n, c13), signs[0])
    b1 = g.a1 + d11u * g.d11  # Eq. 2.5
    d12 = a12 - d11u * g.d11  # Eq. 2.4: from B1 to A2
    d13 = g.a3 - b1  # Eq. 2.7
    d12_len = np.linalg.norm(d12, axis=-1)
    # second tetrahedron (Fig. 2b): b12 unit vector, Eq. 2.6 and 2.8
    c_12 = (b12_len**2 + d12_len**2 - g.d22**2) / (2.0 * b12_len * d12_len)
    c_13 = (b12_len**2 + d13_len**2 - d23_len**2) / (2.0 * b12_len * d13_len)
    b12u, D2 = _third_unit_vector(_unit(d12), _unit(d13), c_12, c_13, signs[1])
    b2 = b1 + b12u * b12_len  # Eq. 2.9
    valid = (D1 >= 0) & (D2 >= 0) & np.isfinite(b2).all(axis=1)
    R, p = horn_batch(np.stack([b1, b2, np.tile(g.a3, (n, 1))], axis=1), np.stack([g.b1f, g.b2f, g.a3f]))
    return VectorMethodResult(b1, b2, R, p, valid)


def horn_batch(points_a: FloatArray, points_b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Horn's absolute orientation for n frames at once: ``points_a`` (n, k, 3), ``points_b`` (k, 3).

    Returns R (n, 3, 3), p (n, 3) with ``points_a ~= R @ points_b + p`` (Eq. 2.10-2.15).
    NaN rows stay NaN.
    """
    ca = points_a.mean(axis=1)
    cb = points_b.mean(axis=0)
    ac = points_a - ca[:, None, :]
    bc = points_b - cb
    S = np.einsum("ki,nkj->nij", bc, ac)
    Sxx, Sxy, Sxz = S[:, 0, 0], S[:, 0, 1], S[:, 0, 2]
    Syx, Syy, Syz = S[:, 1, 0], S[:, 1, 1], S[:, 1, 2]
    Szx, Szy, Szz = S[:, 2, 0], S[:, 2, 1], S[:, 2, 2]
    N = np.stack([
        np.stack([Sxx + Syy + Szz, Syz - Szy, Szx - Sxz, Sxy - Syx], -1),
        np.stack([Syz - Szy, Sxx - Syy - Szz, Sxy + Syx, Szx + Sxz], -1),
        np.stack([Szx - Sxz, Sxy + Syx, -Sxx + Syy - Szz, Syz + Szy], -1),
        np.stack([Sxy - Syx, Szx + Sxz, Syz + Szy, -Sxx - Syy + Szz], -1),
    ], -2)
    ok = np.isfinite(N).all(axis=(1, 2))
    q = np.full((len(N), 4), np.nan)
    if ok.any():
        w, V = np.linalg.eigh(N[ok])
        q[ok] = V[:, :, -1]
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    q0, qx, qy, qz = q.T
    R: FloatArray = np.stack([
        np.stack([q0 * q0 + qx * qx - qy * qy - qz * qz, 2 * (qx * qy - q0 * qz), 2 * (qx * qz + q0 * qy)], -1),
        np.stack([2 * (qy * qx + q0 * qz), q0 * q0 - qx * qx + qy * qy - qz * qz, 2 * (qy * qz - q0 * qx)], -1),
        np.stack([2 * (qz * qx - q0 * qy), 2 * (qz * qy + q0 * qx), q0 * q0 - qx * qx - qy * qy + qz * qz], -1),
    ], -2)
    p: FloatArray = ca - np.einsum("nij,j->ni", R, cb)
    return R, p
