"""Attitude as a unit quaternion: the integrators' state where ZYX Euler angles are singular.

Euler angles (docs/spec.md section 1: ZYX, Fossen's R = Rz(psi) Ry(theta) Rx(phi)) are the
file format and the model's 12-state interface, but their kinematics ``T(phi, theta)``
divide by cos(theta) and fail at pitch +-90 deg. A unit quaternion
``q = (eta, eps1, eps2, eps3)`` has the regular kinematics ``q' = q (x) (0, Omega) / 2``
everywhere; the integrators (:func:`odin_ocp.model.dynamics.rk4_step` with
``attitude="quaternion"``, :func:`odin_ocp.model.simulate.simulate`) carry it inside a step
and convert at the step boundaries.

Every function comes twice: in CasADi (SX, MX or DM; suffix-less) and in NumPy (``_np``),
the same formulas. The NumPy twins take a trailing axis of 3 or 4 and broadcast over the
leading ones.

Euler angles from a rotation matrix (Day, "Extracting Euler angles from a rotation matrix",
2014): ``psi = atan2(r21, r11)``, ``theta = atan2(-r31, c(psi) r11 + s(psi) r21)`` and
``phi = atan2(s(psi) r13 - c(psi) r23, c(psi) r22 - s(psi) r12)``. They equal the textbook
``asin(-r31)`` and ``atan2(r32, r33)`` but stay accurate near pitch +-90 deg: there asin
loses half the digits (its slope is 1 / cos(theta)) and r32, r33 vanish, while these
arguments keep magnitude 1, so R rebuilt from the angles is R to rounding even where phi
and psi alone are ill-defined. Angles come back with phi, psi in [-180, 180] deg and
theta in [-90, 90] deg, the representation a navigation filter outputs;
:func:`nearest_branch` moves phi and psi by whole turns to continue a previous value.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

_TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------- CasADi
def quaternion_from_euler(phi, theta, psi):
    """Unit quaternion (eta, eps1, eps2, eps3) of R(phi, theta, psi) (4,), eta >= 0 for |angles| < 180 deg."""
    cph, sph = ca.cos(phi / 2), ca.sin(phi / 2)
    cth, sth = ca.cos(theta / 2), ca.sin(theta / 2)
    cps, sps = ca.cos(psi / 2), ca.sin(psi / 2)
    return ca.vertcat(cph * cth * cps + sph * sth * sps,
                      sph * cth * cps - cph * sth * sps,
                      cph * sth * cps + sph * cth * sps,
                      cph * cth * sps - sph * sth * cps)


def rotation_from_quaternion(q):
    """Body-to-earth rotation (3 x 3) of a unit quaternion (Fossen's R(q))."""
    eta, e1, e2, e3 = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (e2 * e2 + e3 * e3), 2 * (e1 * e2 - e3 * eta), 2 * (e1 * e3 + e2 * eta)),
        ca.horzcat(2 * (e1 * e2 + e3 * eta), 1 - 2 * (e1 * e1 + e3 * e3), 2 * (e2 * e3 - e1 * eta)),
        ca.horzcat(2 * (e1 * e3 - e2 * eta), 2 * (e2 * e3 + e1 * eta), 1 - 2 * (e1 * e1 + e2 * e2)),
    )


def euler_from_rotation(rot):
    """ZYX Euler angles (phi, theta, psi) (3,) of a rotation matrix (see the module text)."""
    psi = ca.atan2(rot[1, 0], rot[0, 0])
    cps, sps = ca.cos(psi), ca.sin(psi)
    # c(psi) r11 + s(psi) r21 = cos(theta) >= 0; fmax keeps theta within [-90, 90] deg at rounding.
    theta = ca.atan2(-rot[2, 0], ca.fmax(cps * rot[0, 0] + sps * rot[1, 0], 0))
    phi = ca.atan2(sps * rot[0, 2] - cps * rot[1, 2], cps * rot[1, 1] - sps * rot[0, 1])
    return ca.vertcat(phi, theta, psi)


def euler_from_quaternion(q):
    """ZYX Euler angles (3,) of a unit quaternion."""
    return euler_from_rotation(rotation_from_quaternion(q))


def quaternion_rate(q, omega):
    """q' = q (x) (0, Omega) / 2 for body rates Omega = (p, q, r) (4,); keeps |q| in exact arithmetic."""
    eta, e = q[0], q[1:4]
    return 0.5 * ca.vertcat(-ca.dot(e, omega), eta * omega + ca.cross(e, omega))


def nearest_branch(angle, reference):
    """``angle`` plus the whole turns that bring it within half a turn of ``reference``.

    The shift is piecewise constant, so derivatives pass through ``angle`` unchanged.
    """
    return angle + _TWO_PI * ca.floor((reference - angle) / _TWO_PI + 0.5)


# ---------------------------------------------------------------- NumPy twins
def quaternion_from_euler_np(angles) -> np.ndarray:
    """:func:`quaternion_from_euler` of ``angles[..., 3]`` -> ``(..., 4)``."""
    angles = np.asarray(angles, float)
    c, s = np.cos(angles / 2), np.sin(angles / 2)
    cph, cth, cps = c[..., 0], c[..., 1], c[..., 2]
    sph, sth, sps = s[..., 0], s[..., 1], s[..., 2]
    return np.stack([cph * cth * cps + sph * sth * sps,
                     sph * cth * cps - cph * sth * sps,
                     cph * sth * cps + sph * cth * sps,
                     cph * cth * sps - sph * sth * cps], axis=-1)


def rotation_from_quaternion_np(q) -> np.ndarray:
    """:func:`rotation_from_quaternion` of ``q[..., 4]`` (unit) -> ``(..., 3, 3)``."""
    q = np.asarray(q, float)
    eta, e1, e2, e3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [[1 - 2 * (e2 * e2 + e3 * e3), 2 * (e1 * e2 - e3 * eta), 2 * (e1 * e3 + e2 * eta)],
            [2 * (e1 * e2 + e3 * eta), 1 - 2 * (e1 * e1 + e3 * e3), 2 * (e2 * e3 - e1 * eta)],
            [2 * (e1 * e3 - e2 * eta), 2 * (e2 * e3 + e1 * eta), 1 - 2 * (e1 * e1 + e2 * e2)]]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def rotation_from_euler_np(angles) -> np.ndarray:
    """R(phi, theta, psi) of ``angles[..., 3]`` -> ``(..., 3, 3)`` (the twin of :func:`odin_ocp.model.effects.rotation`)."""
    angles = np.asarray(angles, float)
    cph, cth, cps = (np.cos(angles[..., i]) for i in range(3))
    sph, sth, sps = (np.sin(angles[..., i]) for i in range(3))
    rows = [[cps * cth, -sps * cph + cps * sth * sph, sps * sph + cps * cph * sth],
            [sps * cth, cps * cph + sph * sth * sps, -cps * sph + sth * sps * cph],
            [-sth, cth * sph, cth * cph]]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def euler_from_rotation_np(rot) -> np.ndarray:
    """:func:`euler_from_rotation` of ``rot[..., 3, 3]`` -> ``(..., 3)``."""
    rot = np.asarray(rot, float)
    psi = np.arctan2(rot[..., 1, 0], rot[..., 0, 0])
    cps, sps = np.cos(psi), np.sin(psi)
    theta = np.arctan2(-rot[..., 2, 0], np.maximum(cps * rot[..., 0, 0] + sps * rot[..., 1, 0], 0.0))
    phi = np.arctan2(sps * rot[..., 0, 2] - cps * rot[..., 1, 2], cps * rot[..., 1, 1] - sps * rot[..., 0, 1])
    return np.stack([phi, theta, psi], axis=-1)


def euler_from_quaternion_np(q) -> np.ndarray:
    """:func:`euler_from_quaternion` of ``q[..., 4]`` (normalised here) -> ``(..., 3)``."""
    q = np.asarray(q, float)
    return euler_from_rotation_np(rotation_from_quaternion_np(q / np.linalg.norm(q, axis=-1, keepdims=True)))


def nearest_branch_np(angle, reference) -> np.ndarray:
    """:func:`nearest_branch` in NumPy."""
    angle = np.asarray(angle, float)
    return angle + _TWO_PI * np.floor((np.asarray(reference, float) - angle) / _TWO_PI + 0.5)


def wrap_angle(angle) -> np.ndarray:
    """Angles (rad) wrapped to [-pi, pi)."""
    return (np.asarray(angle, float) + math.pi) % _TWO_PI - math.pi


__all__ = ["quaternion_from_euler", "rotation_from_quaternion", "euler_from_rotation", "euler_from_quaternion",
           "quaternion_rate", "nearest_branch", "quaternion_from_euler_np", "rotation_from_quaternion_np",
           "rotation_from_euler_np", "euler_from_rotation_np", "euler_from_quaternion_np", "nearest_branch_np",
           "wrap_angle"]
