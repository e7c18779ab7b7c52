"""The replay's camera: a three-quarter view that shows the whole body and the feet, kept on
the body as it walks (the user's orbit is left alone), and where the robot falls in the
view of each client, from the camera the client reports."""

from __future__ import annotations

import math

import numpy as np

from prepare.robot.kinematics import quat_to_matrix

# from behind-left and above: the legs on both sides show, the feet are not hidden by the body
VIEW_OFFSET = np.array([-1.15, -0.95, 0.7])
FOV_RAD = math.radians(45.0)
BODY_TOP_M = 0.12  # the body's top above the base frame


def frame_robot(client, base: np.ndarray) -> None:
    """Put the camera on the three-quarter view of the robot at ``base``."""
    cam = client.camera
    # order matters to viser: up direction, then position, then the point looked at
    cam.fov = FOV_RAD
    cam.up_direction = (0.0, 0.0, 1.0)
    cam.position = base + VIEW_OFFSET
    cam.look_at = base + np.array([0.0, 0.0, -0.15])  # between the body and the feet


def follow(client, base: np.ndarray, state: dict) -> None:
    """Keep the camera on the body while leaving the user's orbit alone: move by the body's
    step; a first frame (or a new item) starts from the three-quarter view."""
    last = state.get("last_base")
    state["last_base"] = base
    if last is None:
        frame_robot(client, base)
        return
    delta = base - last
    if np.any(delta):
        cam = client.camera
        look = np.asarray(cam.look_at) + delta
        cam.position = np.asarray(cam.position) + delta
        cam.look_at = look


def framing(client, points: np.ndarray) -> dict[str, float] | None:
    """Where ``points`` (world, (K, 3)) fall in the client's view: the share of the view's
    height their bounding box spans and its centre (0..1 from the top left), by the camera
    the client last reported (viser's OpenCV convention: x right, y down, z forward). None
    when a point is behind the camera."""
    cam = client.camera
    cam_pts = (np.asarray(points, float) - np.asarray(cam.position)) @ quat_to_matrix(cam.wxyz)
    if np.any(cam_pts[:, 2] <= 1e-6):
        return None
    tan_y = math.tan(float(cam.fov) / 2)
    tan_x = tan_y * float(cam.aspect)
    x = cam_pts[:, 0] / cam_pts[:, 2] / tan_x  # -1..1 across the view
    y = cam_pts[:, 1] / cam_pts[:, 2] / tan_y
    return {
        "height_share": float((y.max() - y.min()) / 2),
        "width_share": float((x.max() - x.min()) / 2),
        "centre_x": float((x.max() + x.min()) / 4 + 0.5),
        "centre_y": float((y.max() + y.min()) / 4 + 0.5),
    }


def robot_points(base: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """The points whose box is the robot on screen: the feet, the base, the body's top."""
    return np.vstack([feet.reshape(-1, 3), base[None, :], base[None, :] + [0, 0, BODY_TOP_M]])
