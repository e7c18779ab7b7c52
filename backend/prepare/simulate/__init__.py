"""The physics demo: a robot walking in MuJoCo over patchy ground, logged as MCAP, with ground
truth. The robot is Spot (Menagerie's, or the built-in fallback) or the Unitree Go1
(``robot="unitree_go1"``: Menagerie's model, whose torque motors a PD loop drives; the walk
and the pushes scaled to its legs and mass; the truth's stance load scaled as detection's).

``simulate(minutes=..., seed=..., out_dir=...)`` writes ``<stem>.mcap`` (ROS 2
``sensor_msgs/msg/JointState`` on ``/joint_states`` at 50 Hz, plus
``nav_msgs/msg/Odometry`` on ``/odom`` unless the log has none) and
``<stem>.truth.npz`` beside it. The sensors are ``realistic`` by default: per log, a
draw of encoder noise and bias, velocity and effort noise, effort gain errors,
odometry jitter, drift, jumps and latency (or no odometry, one log in four), stamp
jitter and drops (:mod:`prepare.simulate._sensors`); the walk and the world vary
too (gait period, duty factor, step height, speed, pushes, ramps and steps). Every
drawn parameter is in the truth file's ``meta``. ``sensors="legacy"`` is the
earlier, kinder model: small noise, exact odometry, one gait, slopes as tilted
gravity only.

Slip definition (the ground truth, never read by the app as labels): a foot is
in *stance* once it has been loaded (normal force > ``LOAD_N`` = 40 N on Spot, the robot's
``robot_geometry(...).load_n`` on another: 10.1 N on the Go1) for
``STANCE_MIN_S`` = 40 ms; a stance foot *slides* at a physics step when the
material point of its sphere at the contact moves along the ground faster than
``SLIP_SPEED_MPS`` = 0.15 m/s; a *slip* is a slide lasting at least
``SLIP_MIN_S`` = 30 ms. (A landing foot's brief skid is not a slip.) A logged sample is a
slip sample when any foot slipped during the 20 ms before it. Slips come from the contact
physics only (low friction, slopes, pushes, speed changes); the controller never knows the
friction.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from prepare.errors import BadRequest
from prepare.robot.contact import LOAD_N, SLIP_SPEED_MPS
from prepare.robot.joints import DEFAULT_ROBOT
from prepare.robot.robots import RobotDescription, describe
from prepare.robot.spot import Source
from prepare.simulate import _sensors
from prepare.simulate._controller import CONTROLLERS
from prepare.simulate._feet import STANCE_MIN_S
from prepare.simulate._physics import (
    SLIP_MIN_S,
    Scale,
    Segment,
    WalkParams,
    run_walk,
)
from prepare.simulate._sensors import ODOMETRY_MODES, SENSOR_MODELS, ImuSensor, Sensors
from prepare.simulate._terrain import SURFACES, TERRAINS

__all__ = [
    "CONTROLLERS",
    "LOAD_N",
    "ODOMETRY_MODES",
    "SENSOR_MODELS",
    "SLIP_MIN_S",
    "SLIP_SPEED_MPS",
    "STANCE_MIN_S",
    "SURFACES",
    "TERRAINS",
    "Sensors",
    "SimResult",
    "WalkParams",
    "load_truth",
    "simulate",
]

T0_NS = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z: where simulated logs start
SEGMENT_S = 120.0  # longer logs are walked in parallel pieces
SEGMENT_GAP_NS = 1_000_000_000  # and joined with a 1 s gap (a new recording)
ROS_NAMES = [
    f"{leg}_{part}"
    for leg in ("front_left", "front_right", "rear_left", "rear_right")
    for part in ("hip_x", "hip_y", "knee")
]
STEMS = {DEFAULT_ROBOT: "spot", "unitree_go1": "go1"}


@dataclasses.dataclass(frozen=True)
class SimResult:
    mcap: Path
    truth: Path
    samples: int
    slip_share: float
    falls: int
    model_source: str
    seconds_per_wall_second: float
    sensors: Sensors


def _walk(args: tuple[float, int, str, Source, WalkParams, str]) -> Segment:
    seconds, seed, terrain, source, walk, robot = args
    return run_walk(
        seconds=seconds, seed=seed, terrain=terrain, source=source, walk=walk, robot=robot
    )


def simulate(
    *,
    minutes: float,
    seed: int,
    out_dir: str | Path,
    terrain: str = "mixed",
    jobs: int | None = None,
    source: Source = "auto",
    stem: str | None = None,
    progress: Callable[[float, str], None] | None = None,
    sensors: str = "realistic",
    odometry: str | None = None,
    controller: str = "trot",
    imu: bool = True,
    robot: str = DEFAULT_ROBOT,
) -> SimResult:
    """Simulate ``minutes`` of walking and write the log and its ground truth to ``out_dir``.

    Pieces of up to 2 minutes are walked in ``jobs`` processes (default: one per
    core) and joined with 1 s gaps; ``progress(fraction, stage)`` is told as
    pieces finish. ``sensors`` is ``realistic`` or ``legacy``; ``odometry``
    (``noisy``, ``none`` or ``exact``) forces one odometry condition. ``controller`` is
    ``trot`` or ``walk`` (:mod:`prepare.simulate._controller`); the walk's parameters are
    drawn after every other, so a seed's sensors and world are the same under both. The body
    IMU (``/imu`` at 250 Hz, realistic sensors only) is drawn after that, its noise from a
    stream of its own, so every other topic is what it was before the IMU; ``imu=False``
    leaves it out (with ``odometry="none"``: the forced "neither" condition). ``robot`` is
    Spot (the default) or ``unitree_go1`` (Menagerie's model, torque motors under a PD loop,
    the walk scaled to its legs, its joints named as Unitree's driver names them); a seed
    draws the same sensors and world for both. The same arguments give the same files.
    """
    if minutes <= 0:
        raise BadRequest(f"minutes must be > 0, got {minutes}", minutes=minutes)
    if terrain not in TERRAINS:
        raise BadRequest(
            f"unknown terrain {terrain!r}; expected one of {', '.join(TERRAINS)}", terrain=terrain
        )
    desc = describe(robot)
    scale = Scale.of(robot, source)
    draws = np.random.default_rng([seed, 16])  # the log's parameters: a stream of their own
    sensor = _sensors.draw(draws, sensors, odometry)
    if controller not in CONTROLLERS:
        raise BadRequest(
            f"unknown controller {controller!r}; expected one of {', '.join(CONTROLLERS)}",
            controller=controller,
        )
    walk = WalkParams() if sensors == "legacy" else WalkParams.draw(draws)
    walk = walk.with_controller(controller, draws)
    imu_sensor = _sensors.draw_imu(draws) if imu and sensors == "realistic" else None
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    total = minutes * 60
    pieces = [min(SEGMENT_S, total - k * SEGMENT_S) for k in range(int(np.ceil(total / SEGMENT_S)))]
    tasks = [(p, seed * 1000 + k, terrain, source, walk, robot) for k, p in enumerate(pieces)]
    start = time.perf_counter()
    report = progress or (lambda _f, _s: None)
    segments = _walk_all(tasks, max(1, min(jobs or os.cpu_count() or 1, len(tasks))), report)
    report(0.9, "writing the log")
    speed = total / (time.perf_counter() - start)
    stem = stem or f"{STEMS.get(robot, robot)}_sim_{terrain}_seed{seed}"
    log, truth = _assemble(segments, np.random.default_rng(seed), sensor)
    log["imu"] = _imu(segments, log["offsets"], np.random.default_rng([seed, 41]), imu_sensor)
    mcap_path = _write_mcap(out / f"{stem}.mcap", log, log_names(desc))
    truth_path = out / f"{stem}.truth.npz"
    meta = {
        "seed": seed,
        "minutes": minutes,
        "terrain": terrain,
        "robot": robot,
        **_meta(segments, tasks, sensor, walk.for_robot(scale.length), scale.load_n),
        "imu": imu_sensor.to_dict() if imu_sensor is not None else None,
    }
    np.savez_compressed(truth_path, meta=json.dumps(meta), **truth)
    return SimResult(
        mcap_path,
        truth_path,
        len(log["t_ns"]),
        float(truth["slip"].mean()),
        int(truth["fall"].sum()),
        segments[0].source,
        speed,
        sensor,
    )


def _meta(
    segments: list[Segment], tasks: list[tuple], sensor: Sensors, walk: WalkParams, load_n: float
) -> dict:
    """What the truth file records beside the samples: the definition and every draw."""
    return {
        "model_source": segments[0].source,
        "slip_definition": {
            "load_n": load_n,
            "stance_min_s": STANCE_MIN_S,
            "speed_mps": SLIP_SPEED_MPS,
            "min_duration_s": SLIP_MIN_S,
        },
        "surfaces": SURFACES,
        "sensors": sensor.to_dict(),
        "walk": walk.to_dict(),
        "pieces": [
            {"seed": t[1], "seconds": t[0], "patches": seg.patches}
            for t, seg in zip(tasks, segments)
        ],
    }


def _walk_all(tasks: list[tuple], jobs: int, report: Callable[[float, str], None]) -> list[Segment]:
    """Walk the pieces, in order, in ``jobs`` processes (in this one when ``jobs`` is 1)."""

    def told(k: int) -> None:
        report(0.9 * k / len(tasks), f"walking piece {k + 1} of {len(tasks)}")

    segments: list[Segment] = []
    if jobs == 1:
        for k, task in enumerate(tasks):
            told(k)
            segments.append(_walk(task))
        return segments
    with ProcessPoolExecutor(jobs) as pool:
        futures = [pool.submit(_walk, t) for t in tasks]
        for k, future in enumerate(futures):
            told(k)
            segments.append(future.result())
    return segments


def _assemble(segments: list[Segment], rng: np.random.Generator, sensor: Sensors):
    """Join segments on one clock, add the sensors' noise, jitter and drops; split log from
    truth. The truth is on the joint-state stamps."""
    parts, odom_parts, offset, offsets = [], [], T0_NS, []
    for seg in segments:
        offsets.append(offset)
        n = len(seg.t_ns)
        keep = seg.logged & (rng.random(n) > sensor.joint_drop)
        stamps = offset + seg.t_ns + rng.integers(0, sensor.stamp_jitter_ns, n)
        if sensor.odometry == "noisy":  # a topic of its own: its own drops, late stamps
            odom_keep = seg.logged & (rng.random(n) > sensor.odom_drop)
            odom_t = (
                offset
                + seg.t_ns
                + sensor.odom_latency_ns
                + rng.integers(0, sensor.stamp_jitter_ns, n)
            )
            odom_parts.append((seg, odom_keep, odom_t))
        else:
            odom_parts.append((seg, keep, stamps))
        parts.append((seg, keep, stamps))
        offset = int(stamps[-1]) + SEGMENT_GAP_NS
    cat = lambda f, ps=parts: np.concatenate([f(seg)[k] for seg, k, _ in ps])  # noqa: E731
    t_ns = np.concatenate([s[k] for _, k, s in parts])
    log: dict[str, Any] = {
        "t_ns": t_ns,
        **_sensors.joints(
            sensor,
            rng,
            cat(lambda s: s.position),
            cat(lambda s: s.velocity),
            cat(lambda s: s.effort),
        ),
    }
    log["odometry"] = _odometry(sensor, rng, odom_parts, cat)
    log["offsets"] = offsets  # each segment's start on the log's clock
    truth = {
        "stamp_ns": t_ns,
        "slip": cat(lambda s: s.slip.any(axis=1)),
        "foot_slip": cat(lambda s: s.slip),
        "foot_contact": cat(lambda s: s.contact),
        "foot_slip_speed": cat(lambda s: s.slip_speed),
        "foot_friction": cat(lambda s: s.friction),
        "fall": np.concatenate([_falls_to_logged(seg, keep) for seg, keep, _ in parts]),
        "base_pose": cat(lambda s: s.base_pose),
        "base_vel": cat(lambda s: s.base_vel),
        "position": cat(lambda s: s.position),
    }
    return log, truth


def _odometry(sensor: Sensors, rng: np.random.Generator, odom_parts, cat) -> list[tuple]:
    """The ``/odom`` messages: (stamp, xyz, wxyz[, twist]); none when the log has none.
    The legacy model writes no twist (zeros), as it always did."""
    if sensor.odometry == "none":
        return []
    t = np.concatenate([s[k] for _, k, s in odom_parts])
    pose, twist = _sensors.odometry(
        sensor,
        rng,
        t,
        cat(lambda s: s.base_pose, odom_parts),
        cat(lambda s: s.base_vel, odom_parts),
    )
    if sensor.model == "legacy":
        return [(int(a), p[:3], p[3:]) for a, p in zip(t, pose)]
    return [(int(a), p[:3], p[3:], w) for a, p, w in zip(t, pose, twist)]


def _imu(segments: list[Segment], offsets: list[int], rng, s: ImuSensor | None) -> list:
    """The ``/imu`` messages: (stamp, gyro, accel), on the joint states' clock (each segment
    from its offset, as :func:`_assemble` joined them); none without an IMU."""
    if s is None:
        return []
    out = []
    for seg, offset in zip(segments, offsets):
        keep = seg.imu_logged & (rng.random(len(seg.imu)) > s.drop)
        t = seg.imu[:, 0]
        reading = _sensors.imu(s, rng, t, seg.imu[:, 1:])
        stamps = offset + np.round(t * 1e9).astype(np.int64) + s.latency_ns
        stamps = stamps + rng.integers(0, s.jitter_ns, len(t))
        out += [(int(a), r[:3], r[3:]) for a, r in zip(stamps[keep], reading[keep])]
    return out


def _falls_to_logged(seg: Segment, keep: np.ndarray) -> np.ndarray:
    """A fall marks the first logged sample after it (the fall itself is not logged)."""
    marks = np.zeros(len(seg.t_ns), bool)
    for i in np.flatnonzero(seg.fall):
        later = np.flatnonzero(keep[i:])
        if later.size:
            marks[i + later[0]] = True
    return marks[keep]


def log_names(desc: RobotDescription) -> list[str]:
    """The joint names a robot's driver writes: Spot's ROS names, else the model's (Unitree's
    ``FL_hip_joint``, as its ROS driver names them)."""
    return ROS_NAMES if desc.name == DEFAULT_ROBOT else list(desc.joints)


def _write_mcap(path: Path, log, names: list[str]) -> Path:
    # here, not at the top: keeps mcap out of start-up
    from prepare.ingest.encode import write_joint_state_mcap

    return write_joint_state_mcap(
        path,
        log["t_ns"],
        names,
        log["position"],
        log["velocity"],
        log["effort"],
        odometry=log["odometry"],
        imu=log["imu"],
    )


def load_truth(path: str | Path) -> dict[str, np.ndarray]:
    """The ground truth written beside a simulated log (plus ``meta`` as a dict)."""
    with np.load(path) as z:
        out = {k: z[k] for k in z.files}
    out["meta"] = json.loads(str(out["meta"]))
    return out
