"""One simulated walk: the physics loop, the sensors, and the ground truth."""

from __future__ import annotations

import dataclasses

import numpy as np

from prepare.robot.contact import SLIP_SPEED_MPS
from prepare.robot.joints import DEFAULT_ROBOT
from prepare.robot.robots import describe
from prepare.robot.spot import Source, SpotModel, robot_spec
from prepare.simulate import _terrain
from prepare.simulate._controller import (
    GAIT_FIELDS,
    Gait,
    Trot,
)
from prepare.simulate._feet import TIMESTEP_S, Feet, imu_reading, long_runs
from prepare.simulate._params import LEGACY_WALK, Scale, WalkParams

CONTROL_EVERY = 2  # the controller runs at 250 Hz, the physics at 500 Hz
IMU_EVERY = 2  # the body IMU reads at 250 Hz
SLIP_MIN_S = 0.03  # a slide must last this long to be a slip
FALL_HEIGHT_M = 0.22  # Spot's; another robot's is scaled by its standing height
DROP_M = 0.04  # a reset puts Spot down from this much above its standing height (scaled)
SETTLE_S = 1.5  # not logged after a reset: the robot stands up again
MAX_TURN = 0.5  # headings wander within +-0.5 rad of +x


@dataclasses.dataclass
class Segment:
    """What one walk produced; per logged sample unless said otherwise. Times in ns."""

    t_ns: np.ndarray  # (N,) true sample times
    position: np.ndarray  # (N, 12) [rad]
    velocity: np.ndarray  # (N, 12) [rad/s]
    effort: np.ndarray  # (N, 12) [N m]
    base_pose: np.ndarray  # (N, 7) x y z qw qx qy qz
    base_vel: np.ndarray  # (N, 6) linear [m/s] in the world, angular [rad/s] in the body
    contact: np.ndarray  # (N, 4) bool: foot loaded at the sample
    slip_speed: np.ndarray  # (N, 4) [m/s] largest contact-point speed in the sample
    friction: np.ndarray  # (N, 4) friction of the patch under each foot
    slip: np.ndarray  # (N, 4) bool: the foot slipped during the sample
    fall: np.ndarray  # (N,) bool: a fall happened during the sample
    logged: np.ndarray  # (N,) bool: False while settling after a reset
    source: str
    patches: list[dict] = dataclasses.field(default_factory=list)  # the ground walked on
    # the body IMU at the control rate (IMU_EVERY physics steps): (K, 7) true time [s], gyro
    # [rad/s] and proper acceleration [m/s^2] in the body frame at the base's origin (where
    # each robot's imu site is), and whether each reading falls in a logged sample
    imu: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 7)))
    imu_logged: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, bool))


def build_world(
    terrain: str,
    length_m: float,
    rng: np.random.Generator,
    source: Source = "auto",
    relief: _terrain.Relief | None = None,
    robot: str = DEFAULT_ROBOT,
):
    desc = describe(robot)
    spec, chosen = robot_spec(robot, source)
    spec.option.timestep = TIMESTEP_S
    for body in spec.bodies:
        if body.name not in ("world", desc.base):
            for geom in body.geoms:
                if geom.name not in desc.feet:
                    geom.contype = geom.conaffinity = 0  # legs touch the ground by their feet
    for name in desc.feet:
        spec.geom(name).priority = 0  # the ground's friction decides
    patches = _terrain.layout(terrain, length_m, rng, relief or _terrain.Relief())
    _terrain.add_to_spec(spec, patches)
    model = spec.compile()
    return model, SpotModel.from_model(model, chosen, desc), patches


class _Pushes:
    def __init__(
        self,
        rng: np.random.Generator,
        seconds: float,
        per_minute: float,
        newtons: tuple[float, float] = (60.0, 200.0),
    ) -> None:
        n = rng.poisson(per_minute * seconds / 60)
        self.start = np.sort(rng.uniform(3, max(3.1, seconds), n))
        self.force = rng.uniform(*newtons, n)[:, None] * _unit(rng.normal(size=(n, 2)))
        self.length = rng.uniform(0.1, 0.25, n)

    def force_at(self, t: float) -> np.ndarray:
        i = np.searchsorted(self.start, t) - 1
        if i >= 0 and t < self.start[i] + self.length[i]:
            return self.force[i]
        return np.zeros(2)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True).clip(1e-9)


def _gravity(p: _terrain.Patch) -> np.ndarray:
    # On a slope of pitch p uphill along +x, gravity in the level frame tilts towards -x.
    return 9.81 * np.array(
        [-np.sin(p.pitch), np.sin(p.roll) * np.cos(p.pitch), -np.cos(p.pitch) * np.cos(p.roll)]
    )


def run_walk(
    *,
    seconds: float,
    seed: int,
    terrain: str = "mixed",
    rate_hz: int = 50,
    pushes_per_minute: float | None = None,
    source: Source = "auto",
    walk: WalkParams = LEGACY_WALK,
    robot: str = DEFAULT_ROBOT,
) -> Segment:
    """Simulate ``seconds`` of walking; the robot is reset after each fall. ``walk`` is in
    Spot's proportions; another robot walks it scaled (:meth:`WalkParams.for_robot`)."""
    # here, not at the top: keeps MuJoCo out of start-up
    import mujoco

    rng = np.random.default_rng(seed)
    scale = Scale.of(robot, source)
    walk = walk.for_robot(scale.length)
    model, spot, patches = build_world(
        terrain, max(0.8, walk.speed_mps[1]) * seconds + 10, rng, source, walk.relief, robot
    )
    data = mujoco.MjData(model)
    trot, feet, pushes = _actors(rng, model, spot, walk, seconds, pushes_per_minute, scale)
    _reset(model, data, spot, scale, x=0.0, y=0.0, z=_terrain.ground_z(patches, 0.0))
    fall_height = FALL_HEIGHT_M * scale.height
    steps_per_sample = round(1 / (rate_hz * TIMESTEP_S))
    n_samples = int(seconds * rate_hz)
    rec: dict[str, list] = {
        k: []
        for k in (
            "t",
            "pos",
            "vel",
            "eff",
            "pose",
            "twist",
            "load",
            "speed",
            "mu",
            "fall",
            "logged",
            "slip_steps",
            "imu",
        )
    }
    wander = _Wander(rng, trot, spot, walk.speed_mps)
    settle_until = SETTLE_S  # the first drop onto the feet is not logged
    trot.reset(settle_until)
    step_speed, step_load = np.zeros((steps_per_sample, 4)), np.zeros((steps_per_sample, 4))
    step_stance = np.zeros((steps_per_sample, 4), bool)
    step_imu = np.zeros((steps_per_sample // IMU_EVERY, 7))
    for _sample in range(n_samples):
        fell = False
        for k in range(steps_per_sample):
            wander.steer(data)
            here = _terrain.patch_at(patches, float(data.qpos[0]))
            model.opt.gravity[:] += 0.01 * (_gravity(here) - model.opt.gravity)
            data.xfrc_applied[spot.base_body, :2] = pushes.force_at(data.time)
            standing = data.time < settle_until
            if k % CONTROL_EVERY == 0:
                trot.servo.target = spot.home_joints if standing else trot.targets(model, data)
            trot.servo.apply(data)
            mujoco.mj_step(model, data)
            step_load[k], step_speed[k], step_stance[k] = feet.measure(data)
            if k % IMU_EVERY == IMU_EVERY - 1:
                step_imu[k // IMU_EVERY] = imu_reading(model, data, spot)
        up_z = data.xmat[spot.base_body][8]
        if (
            data.qpos[2] - _terrain.ground_z(patches, float(data.qpos[0])) < fall_height
            or up_z < 0.5
        ):
            fell = True
            x = float(data.qpos[0]) + 0.3
            _reset(
                model,
                data,
                spot,
                scale,
                x=x,
                y=float(data.qpos[1]),
                z=_terrain.ground_z(patches, x),
            )
            settle_until = data.time + SETTLE_S
            trot.reset(settle_until)
        _record(
            rec,
            data,
            spot,
            patches,
            step_load,
            step_speed,
            step_stance,
            fell,
            logged=data.time >= settle_until,
            load_n=scale.load_n,
        )
        rec["imu"].append(step_imu.copy())
    seg = _segment(rec, spot.source, scale.load_n)
    seg.patches = [dataclasses.asdict(p) for p in patches]
    return seg


def _actors(
    rng,
    model,
    spot: SpotModel,
    walk: WalkParams,
    seconds: float,
    pushes_per_minute: float | None,
    scale: Scale,
) -> tuple[Trot, Feet, _Pushes]:
    """The walk's controller, its foot sensors and the pushes it will meet (in proportion to
    the robot's mass)."""
    per_minute = walk.pushes_per_minute if pushes_per_minute is None else pushes_per_minute
    gait = Gait(**{k: getattr(walk, k) for k in GAIT_FIELDS})
    push_n = walk.push_n
    if scale.mass != 1.0:
        push_n = (push_n[0] * scale.mass, push_n[1] * scale.mass)
    feet = Feet(model, spot, scale.load_n)
    return Trot(spot, gait), feet, _Pushes(rng, seconds, per_minute, push_n)


class _Wander:
    """A new speed and heading goal every 3-10 s, and the yaw rate that steers towards it."""

    def __init__(
        self,
        rng: np.random.Generator,
        trot: Trot,
        spot: SpotModel,
        speeds: tuple[float, float] = (0.3, 0.8),
    ) -> None:
        self.rng, self.trot, self.spot, self.speeds = rng, trot, spot, speeds
        self.heading_goal, self.next_change = 0.0, 0.0

    def steer(self, data) -> None:
        if data.time >= self.next_change:
            self.trot.gait.target_speed_mps = float(self.rng.uniform(*self.speeds))
            self.heading_goal = float(self.rng.uniform(-MAX_TURN, MAX_TURN))
            self.next_change = data.time + self.rng.uniform(3, 10)
        self.trot.gait.target_yaw_rate = _steer(data, self.spot, self.heading_goal)


def _steer(data, spot: SpotModel, heading_goal: float) -> float:
    """Yaw rate [rad/s] towards a heading: the walk wanders but keeps going along +x."""
    rot = data.xmat[spot.base_body]
    yaw = np.arctan2(rot[3], rot[0])
    error = (heading_goal - yaw + np.pi) % (2 * np.pi) - np.pi
    return float(np.clip(1.5 * error, -0.4, 0.4))


def _reset(
    model, data, spot: SpotModel, scale: Scale, *, x: float, y: float, z: float = 0.0
) -> None:
    # here, not at the top: keeps MuJoCo out of start-up
    import mujoco

    now = data.time
    mujoco.mj_resetData(model, data)
    data.time = now  # the clock runs on through a reset
    drop = spot.home_height_m + DROP_M * scale.height
    data.qpos[:] = spot.home_qpos(height=drop)
    data.qpos[0], data.qpos[1], data.qpos[2] = x, y, z + drop
    mujoco.mj_forward(model, data)


def _record(
    rec, data, spot, patches, step_load, step_speed, step_stance, fell, logged, load_n
) -> None:
    rec["t"].append(data.time)
    rec["pos"].append(data.qpos[spot.qpos_adr].copy())
    rec["vel"].append(data.qvel[spot.dof_adr].copy())
    rec["eff"].append(data.actuator_force[spot.actuator].copy())
    rec["pose"].append(data.qpos[:7].copy())
    rec["twist"].append(data.qvel[:6].copy())
    rec["load"].append(step_load[-1].copy())
    sliding = step_stance & (step_speed > SLIP_SPEED_MPS)
    rec["slip_steps"].append(sliding.copy())
    rec["speed"].append(np.where(step_load > load_n, step_speed, 0.0).max(axis=0))
    rec["mu"].append(
        [
            _terrain.patch_at(patches, float(x)).friction
            for x in data.geom_xpos[spot.foot_geom][:, 0]
        ]
    )
    rec["fall"].append(fell)
    rec["logged"].append(logged and not fell)


def _segment(rec, source: str, load_n: float) -> Segment:
    steps = np.concatenate(rec["slip_steps"])  # (n_steps, 4) at physics rate
    per_sample = len(rec["slip_steps"][0])
    slip_steps = np.zeros_like(steps)
    min_steps = int(round(SLIP_MIN_S / TIMESTEP_S))
    for leg in range(4):
        slip_steps[:, leg] = long_runs(steps[:, leg], min_steps)
    slip = np.asarray(slip_steps.reshape(-1, per_sample, 4).any(axis=1))
    return Segment(
        t_ns=np.round(np.array(rec["t"]) * 1e9).astype(np.int64),
        position=np.array(rec["pos"]),
        velocity=np.array(rec["vel"]),
        effort=np.array(rec["eff"]),
        base_pose=np.array(rec["pose"]),
        base_vel=np.array(rec["twist"]),
        contact=np.array(rec["load"]) > load_n,
        slip_speed=np.array(rec["speed"]),
        friction=np.array(rec["mu"]),
        slip=slip,
        fall=np.array(rec["fall"]),
        logged=np.array(rec["logged"]),
        source=source,
        imu=np.concatenate(rec["imu"]),
        imu_logged=np.repeat(np.array(rec["logged"]), len(rec["imu"][0])),
    )
