"""Contact mechanics of one leg from its joint states (numpy only: the robot-side predictor
imports it, as detection does).

* the foot's velocity relative to the body is ``J_i(q) q_dot`` from the measured joint
  velocities (differentiating noisy positions over jittered stamps is noise);
* the ground's force on the foot is ``-J_i^-T tau_i`` from the efforts;
* a foot on the ground shares the body's rigid motion, so :func:`rigid_residual` of the
  planted feet shows the one that slides;
* what slides is the foot sphere's *contact point*, not its centre: a sphere rolling as the
  shin turns moves its centre at ``w x r`` while its contact point stays put
  (:func:`contact_points`);
* a foot is planted when it is low *and* loaded (:func:`planted`): the one stance rule.
"""

from __future__ import annotations

import numpy as np

from prepare.robot.kinematics import FOOT_RADIUS_M, LOAD_N, STANCE_HEIGHT_M, LegGeometry

# What "planted" means (:func:`planted`), for detection and for the slip model's foot cues:
# LOAD_N and STANCE_HEIGHT_M are Spot's, each robot's own are on its LegGeometry
LOW_WINDOW_S = 0.7  # "recent": longer than one gait cycle
# A stance foot moving faster than this along the ground slips: the simulator's truth,
# the foot cues' line and the replay's foot colours all use it
SLIP_SPEED_MPS = 0.15


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` over the last axis of 3-vectors: the same products and differences
    without its axis handling (19 us against 48 us a call on one-row arrays here)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def planted(
    height: np.ndarray, lowest: np.ndarray, load: np.ndarray, geo: LegGeometry | None = None
) -> np.ndarray:
    """The stance rule, "low and loaded" (N, 4) bool: a foot within the robot's
    ``stance_height_m`` of its own lowest recent height (``lowest``: over a centred window
    after the fact, over the past on the robot) whose ground force along the vertical
    exceeds its ``load_n`` (Spot's ``STANCE_HEIGHT_M`` and ``LOAD_N`` without ``geo``); a
    NaN load (efforts not logged) leaves the load test out. Low alone is not enough: a swing
    leg's inertial torques can look like 100 N while the foot moves at metres per second."""
    load_n = LOAD_N if geo is None else geo.load_n
    height_m = STANCE_HEIGHT_M if geo is None else geo.stance_height_m
    loaded = np.where(np.isnan(load), True, load > load_n)
    return (height - lowest < height_m) & loaded


def shin_rates(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Angular velocity of each lower leg relative to the body (N, 4, 3) in the body frame:
    hip x turns about the body's x axis, hip y and the knee about the leg's y axis after
    hip x, ``(0, cos hx, sin hx)``."""
    q4, qd4 = np.asarray(q, float).reshape(-1, 4, 3), np.asarray(qd, float).reshape(-1, 4, 3)
    hx, pitch = q4[..., 0], qd4[..., 1] + qd4[..., 2]
    return np.stack([qd4[..., 0], pitch * np.cos(hx), pitch * np.sin(hx)], axis=-1)


def contact_points(
    feet: np.ndarray,
    rel: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    down: np.ndarray,
    radius: float = FOOT_RADIUS_M,
) -> tuple[np.ndarray, np.ndarray]:
    """Each foot sphere's contact point (N, 4, 3) and that material point's velocity relative
    to the body (N, 4, 3), from the centres ``feet`` and their velocities ``rel``: the point
    ``radius`` along ``down`` (N, 3), the unit vector into the ground in the body frame,
    moves at ``rel + w_shin x (radius * down)``. Spot's shin turning at 3 rad/s in stance
    moves the centre at 0.11 m/s while the contact point rests."""
    arm = radius * np.asarray(down, float)[:, None, :]
    return feet + arm, rel + cross(shin_rates(q, qd), np.broadcast_to(arm, feet.shape))


def leg_jacobians(geo: LegGeometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Feet (N, 4, 3) in the body frame and Jacobians (N, 4, 3, 3): column j is d foot / d
    joint j of that leg (hip x, hip y, knee). Analytic, from the terms of
    :func:`~prepare.robot.kinematics.forward` (tested against its central differences)."""
    q4 = np.asarray(q, float).reshape(-1, 4, 3)
    hx, hy, kn = q4[..., 0], q4[..., 1], q4[..., 2]
    kx, kz, fz = geo.knee[:, 0], geo.knee[:, 2], geo.foot[:, 2]
    c1, s1 = np.cos(hy), np.sin(hy)
    c2, s2 = np.cos(hy + kn), np.sin(hy + kn)
    c0, s0 = np.cos(hx), np.sin(hx)
    x = kx * c1 + kz * s1 + fz * s2  # the leg's sagittal plane, after hip y and knee
    z = -kx * s1 + kz * c1 + fz * c2
    y = geo.uleg[:, 1] + geo.knee[:, 1] + geo.foot[:, 1]
    feet = np.stack(
        [
            geo.hip[:, 0] + geo.uleg[:, 0] + x,
            geo.hip[:, 1] + c0 * y - s0 * z,
            geo.hip[:, 2] + s0 * y + c0 * z,
        ],
        axis=-1,
    )
    jac = np.empty((*feet.shape, 3))
    jac[..., 0, 0], jac[..., 1, 0], jac[..., 2, 0] = 0.0, -s0 * y - c0 * z, c0 * y - s0 * z
    jac[..., 0, 1], jac[..., 1, 1], jac[..., 2, 1] = z, s0 * x, -c0 * x  # dx/dhy = z
    jac[..., 0, 2], jac[..., 1, 2], jac[..., 2, 2] = fz * c2, s0 * fz * s2, -c0 * fz * s2
    return feet, jac


def contact_state(
    jac: np.ndarray, qd: np.ndarray, tau: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Foot velocity relative to the body (N, 4, 3) [m/s] and the ground's force on each foot
    (N, 4, 3) [N], both in the body frame. NaN efforts give NaN forces, and so does a leg
    held straight (no force can be read through a singular Jacobian)."""
    qd4, tau4 = qd.reshape(-1, 4, 3), tau.reshape(-1, 4, 3)
    rel = (jac * qd4[..., None, :]).sum(axis=-1)
    # J^T f = -tau, solved by the adjugate: the columns a, b, c of J are the rows of J^T
    a, b, c = jac[..., 0], jac[..., 1], jac[..., 2]
    bc, ca, ab = cross(b, c), cross(c, a), cross(a, b)
    det = (a * bc).sum(axis=-1)
    num = tau4[..., 0, None] * bc + tau4[..., 1, None] * ca + tau4[..., 2, None] * ab
    ok = np.abs(det) > 1e-6
    force = np.where(ok[..., None], -num / np.where(ok, det, 1.0)[..., None], np.nan)
    return rel, force


def rigid_residual(rel: np.ndarray, feet: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """Each foot's velocity against the rigid motion that best explains the planted feet
    (N, 4, 3), in the body frame; NaN in rows with fewer than two planted feet.

    A planted foot satisfies ``v + w x r_i + rel_i = 0``. Least squares over the planted
    feet: ``v`` drops out about their centroid ``c``, leaving ``K w = -sum (r_i - c) x d_i``
    with ``d_i = rel_i - mean(rel)`` and ``K`` the feet's inertia tensor about ``c``; the
    residual is ``d_i + w x (r_i - c)``. With two feet the rotation about the line through
    them is unobserved (a tiny ridge picks one); it moves neither foot, so the residuals are
    the same whichever is picked.
    """
    w = planted.astype(float)[..., None]
    count = w.sum(axis=1)  # (N, 1)
    mean_rel = (rel * w).sum(axis=1) / np.maximum(count, 1)
    centre = (feet * w).sum(axis=1) / np.maximum(count, 1)
    d, e = rel - mean_rel[:, None], feet - centre[:, None]
    k = (
        w[..., None]
        * ((e * e).sum(-1)[..., None, None] * np.eye(3) - e[..., :, None] * e[..., None, :])
    ).sum(axis=1)
    rhs = -(cross(e, d) * w).sum(axis=1)
    omega = np.linalg.solve(k + 1e-9 * np.eye(3), rhs[..., None])[..., 0]
    res = d + cross(omega[:, None, :], e)
    return np.where((count >= 2)[:, :, None], res, np.nan)
