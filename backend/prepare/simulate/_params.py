"""The walk and the world of one log (:class:`WalkParams`), and a robot's proportions against
Spot's (:class:`Scale`), by which another robot walks Spot's parameters."""

from __future__ import annotations

import dataclasses

import numpy as np

from prepare.robot.joints import DEFAULT_ROBOT
from prepare.robot.robots import SPOT_LEG_M, SPOT_MASS_KG
from prepare.robot.spot import Source, load_robot, robot_geometry
from prepare.simulate import _terrain
from prepare.simulate._controller import CONTROLLERS, PHASE, WALK_PHASE

SPOT_HEIGHT_M = 0.46  # Spot's base standing ("home" key)


@dataclasses.dataclass(frozen=True)
class WalkParams:
    """The walk and the world of one log. The defaults are the legacy walk (one gait, slopes as
    tilted gravity); :meth:`draw` varies them within what a trotting Spot does."""

    period_s: float = 0.5
    duty: float = 0.5
    swing_height_m: float = 0.09
    speed_mps: tuple[float, float] = (0.3, 0.8)  # speed goals are drawn from this range
    pushes_per_minute: float = 1.2
    push_n: tuple[float, float] = (60.0, 200.0)
    relief: _terrain.Relief = _terrain.Relief()
    controller: str = "trot"
    phase: tuple[float, float, float, float] = PHASE
    width_m: float = 0.0
    crouch_m: float = 0.0
    reach_m: float = 0.0

    @classmethod
    def draw(cls, rng: np.random.Generator) -> WalkParams:
        u = lambda a, b: round(float(rng.uniform(a, b)), 4)  # noqa: E731
        return cls(
            period_s=u(0.42, 0.6),
            duty=u(0.5, 0.6),
            swing_height_m=u(0.07, 0.12),
            speed_mps=(u(0.2, 0.4), u(0.6, 1.0)),
            pushes_per_minute=u(0.5, 3.0),
            push_n=(u(40, 80), u(150, 260)),
            relief=_terrain.Relief(
                geometric=True, slope_share=u(0.2, 0.5), step_share=u(0.05, 0.25)
            ),
        )

    def with_controller(self, controller: str, rng: np.random.Generator) -> WalkParams:
        """These parameters for ``controller``. The walk's own draws come from ``rng`` after
        every earlier draw, so a seed's trot (and its sensors and world) stays as it was."""
        if controller not in CONTROLLERS:
            raise ValueError(f"unknown controller {controller!r}; expected one of {CONTROLLERS}")
        if controller == "trot":
            return self
        u = lambda a, b: round(float(rng.uniform(a, b)), 4)  # noqa: E731
        return dataclasses.replace(
            self,
            controller="walk",
            phase=WALK_PHASE,
            period_s=u(0.7, 0.9),
            duty=u(0.65, 0.75),
            swing_height_m=u(0.06, 0.1),
            speed_mps=(u(0.15, 0.3), u(0.35, 0.55)),
            # bounds tried on flat rock (seed 950): a crouch over 4 cm with a wide stance, or
            # feet placed ahead of the hips, made the walk slide on dry rock
            width_m=u(0.01, 0.03),
            crouch_m=u(0.01, 0.035),
            reach_m=u(-0.04, 0.0),
        )

    def for_robot(self, scale: float) -> WalkParams:
        """These parameters for a robot whose legs are ``scale`` times Spot's: lengths in
        proportion, periods and speeds at the same Froude number (by ``sqrt(scale)``)."""
        if scale == 1.0:
            return self
        r = np.sqrt(scale)
        lo, hi = self.relief.step_m
        return dataclasses.replace(
            self,
            period_s=round(self.period_s * r, 4),
            swing_height_m=round(self.swing_height_m * scale, 4),
            speed_mps=(round(self.speed_mps[0] * r, 4), round(self.speed_mps[1] * r, 4)),
            relief=dataclasses.replace(self.relief, step_m=(lo * scale, hi * scale)),
            width_m=round(self.width_m * scale, 4),
            crouch_m=round(self.crouch_m * scale, 4),
            reach_m=round(self.reach_m * scale, 4),
        )

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Scale:
    """A robot against Spot: its leg length, mass and standing height as shares of Spot's,
    and the load [N] that makes its foot loaded (the truth's stance rule)."""

    length: float = 1.0
    mass: float = 1.0
    height: float = 1.0
    load_n: float = 40.0

    @classmethod
    def of(cls, robot: str, source: Source = "auto") -> Scale:
        geo = robot_geometry(robot, source)
        if robot == DEFAULT_ROBOT:
            return cls(load_n=geo.load_n)  # Spot's figures stay exactly as set
        model = load_robot(robot, source)
        length, height = geo.leg_length_m / SPOT_LEG_M, model.home_height_m / SPOT_HEIGHT_M
        return cls(length, model.mass_kg / SPOT_MASS_KG, height, geo.load_n)


LEGACY_WALK = WalkParams()  # one gait, slopes as tilted gravity: the legacy sensors' walk
