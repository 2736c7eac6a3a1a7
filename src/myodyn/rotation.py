"""Rotation matrices (3, 3) as nested tuples, for floats and CasADi symbols alike.

Conventions are OpenSim's (Simbody's): a frame's ``orientation`` is body-fixed x-y-z angles,
R = Rx(a) Ry(b) Rz(c); a joint rotating by q about the unit axis n is Rodrigues' formula
R = cos q I + sin q [n]x + (1 - cos q) n n^T.
"""
from __future__ import annotations

import math

import numpy as np

from . import _ops as op

IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def rotation_matrix(angles):
    """Body-fixed x-y-z rotation (SimTK ``setRotationToBodyFixedXYZ``): R = Rx(a) Ry(b) Rz(c), (3, 3)."""
    a, b, c = (float(v) for v in angles)
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    return ((cb * cc, -cb * sc, sb),
            (ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb),
            (sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb))


def body_fixed_xyz(matrix):
    """The body-fixed x-y-z angles (3,) rad of a rotation matrix (inverse of :func:`rotation_matrix`)."""
    m = np.asarray(matrix, dtype=float)
    b = math.atan2(m[0, 2], math.hypot(m[0, 0], m[0, 1]))
    if math.hypot(m[0, 0], m[0, 1]) < 1e-12:          # gimbal lock: put the whole z-x rotation in a
        return (math.atan2(m[2, 1], m[1, 1]), b, 0.0)
    return (math.atan2(-m[1, 2], m[2, 2]), b, math.atan2(-m[0, 1], m[0, 0]))


def about_axis(axis, angle):
    """Rotation by ``angle`` (rad; float or symbol) about the unit vector ``axis`` (3,) (Rodrigues).
    Axes along x, y or z give the elementary rotation, with exact zeros and ones."""
    x, y, z = axis
    c, s = op.cos(angle), op.sin(angle)
    if (x, y, z) == (0.0, 0.0, 1.0):
        return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
    if (x, y, z) == (0.0, 1.0, 0.0):
        return ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))
    if (x, y, z) == (1.0, 0.0, 0.0):
        return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))
    v = 1.0 - c
    return ((c + v * x * x, v * x * y - s * z, v * x * z + s * y),
            (v * x * y + s * z, c + v * y * y, v * y * z - s * x),
            (v * x * z - s * y, v * y * z + s * x, c + v * z * z))


def matmul(a, b):
    """(3, 3) @ (3, 3) of nested tuples (entries floats or symbols)."""
    return tuple(tuple(_sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)) for i in range(3))


def apply(m, v):
    """(3, 3) @ (3,)."""
    return tuple(_sum(m[i][k] * v[k] for k in range(3)) for i in range(3))


def transpose(m):
    return tuple(tuple(m[j][i] for j in range(3)) for i in range(3))


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a, b):
    return _sum(x * y for x, y in zip(a, b))


def add(a, b):
    return tuple(x + y for x, y in zip(a, b))


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def scale(s, a):
    return tuple(s * x for x in a)


def is_identity(m, tol=0.0):
    return all(abs(float(m[i][j]) - (1.0 if i == j else 0.0)) <= tol for i in range(3) for j in range(3))


def _sum(terms):
    """A sum that skips exact float zeros (keeps symbolic expressions small)."""
    total = 0.0
    for t in terms:
        if isinstance(t, float) and t == 0.0:
            continue
        total = t if (isinstance(total, float) and total == 0.0) else total + t
    return total
