"""The replay's camera: a three-quarter view that shows the whole body and the feet, kept on
the body as it walks (the user's orbit is left alone), and where the robot falls in the
view of each client, from the camera the client reports."""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from prepare.robot.kinematics import quat_to_matrix

# from behind-left and above: the legs on both sides show, the feet are not hidden by the body
VIEW_OFFSET = np.array([-1.15, -0.95, 0.7])
FOV_RAD = math.radians(45.0)
BODY_TOP_M = 0.12  # the body's top above the base frame
ECHO_M = 5e-3  # a reported camera this close to one the server sent is that one's echo


def frame_robot(client, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Put the camera on the three-quarter view of the robot at ``base``; the pose set
    (position, point looked at)."""
    cam = client.camera
    pose = (base + VIEW_OFFSET, base + np.array([0.0, 0.0, -0.15]))  # between body and feet
    # order matters to viser: up direction, then position, then the point looked at
    cam.fov = FOV_RAD
    cam.up_direction = (0.0, 0.0, 1.0)
    cam.position, cam.look_at = pose
    return pose


def follow(client, base: np.ndarray, state: dict) -> None:
    """Keep the camera on the body while leaving the user's orbit alone: move by the body's
    step; a first frame (or a new item) starts from the three-quarter view."""
    last = state.get("last_base")
    state["last_base"] = base
    sent = state.setdefault("camera_sent", deque(maxlen=64))
    if last is None:
        sent.append(frame_robot(client, base))
        return
    delta = base - last
    if np.any(delta):
        cam = client.camera
        pose = (np.asarray(cam.position) + delta, np.asarray(cam.look_at) + delta)
        cam.position, cam.look_at = pose
        sent.append(pose)


def moved_by_user(client, state: dict) -> bool:
    """Whether the camera the client just reported is the user's orbit or zoom. The client
    reports every change, its echo of the server's own moves too, up to a second late in a
    loaded software-WebGL browser: a report equal to a pose the server sent is that echo, and
    so is any report before the first echo (the client's own starting view)."""
    cam, sent = client.camera, state.get("camera_sent", ())
    here = (np.asarray(cam.position), np.asarray(cam.look_at))
    # a snapshot: the playback thread appends to the deque while viser's thread reads it
    for pose in tuple(sent):
        if all(np.allclose(a, b, atol=ECHO_M) for a, b in zip(here, pose, strict=True)):
            state["camera_echoed"] = True
            return False
    return bool(state.get("camera_echoed"))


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
