"""Ground made of patches: surfaces of different friction, slopes, laid out along x.

Two kinds of slope. *Tilted gravity* (``pitch``, ``roll``): while the robot is on
the patch gravity tilts (an inclined infinite plane is the same as a level one
under tilted gravity), so the patch stays a flat box. *Geometry* (``ramp``, and
steps as jumps of ``z0`` between patches): the box itself is inclined or raised,
with real edges to meet; the realistic world uses ramps and steps for the slope
along the walk and keeps tilted gravity for the side slope.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from prepare.errors import BadRequest

# Coulomb friction of each surface against a rubber foot; mud is also soft.
SURFACES: dict[str, float] = {
    "dry_rock": 0.9,
    "dust": 0.55,
    "wet_rock": 0.4,
    "mud": 0.25,
    "ice": 0.1,
}
SOFT = {"mud": 0.008}  # contact time constant [s]; others use the foot's 0.004
TERRAINS = ("mixed", "flat_rock", *SURFACES)
_MIX = {"dry_rock": 0.42, "dust": 0.2, "wet_rock": 0.21, "mud": 0.1, "ice": 0.07}
_SMALL = {"ice": (1.5, 4.0), "mud": (2.0, 6.0)}
_COLORS = {
    "dry_rock": (0.45, 0.42, 0.38),
    "dust": (0.7, 0.62, 0.48),
    "wet_rock": (0.3, 0.33, 0.38),
    "mud": (0.36, 0.27, 0.18),
    "ice": (0.75, 0.88, 0.95),
}


@dataclasses.dataclass(frozen=True)
class Patch:
    x0: float  # [m] patch covers x in [x0, x1), all y
    x1: float
    surface: str
    friction: float
    pitch: float  # slope along x as tilted gravity [rad], > 0 uphill
    roll: float  # side slope as tilted gravity [rad]
    z0: float = 0.0  # [m] height of the ground at x0 (steps are jumps between patches)
    ramp: float = 0.0  # geometric slope along x [rad], > 0 uphill

    def z_at(self, x: float) -> float:
        return self.z0 + (x - self.x0) * float(np.tan(self.ramp))


@dataclasses.dataclass(frozen=True)
class Relief:
    """How much geometry a layout has: the share of patches that are ramps (else slopes
    stay tilted gravity), and the share of patch joins that are steps of ``step_m``."""

    geometric: bool = False
    slope_share: float = 0.25
    step_share: float = 0.0
    step_m: tuple[float, float] = (0.02, 0.05)


def layout(
    terrain: str, length_m: float, rng: np.random.Generator, relief: Relief = Relief()
) -> list[Patch]:
    """Patches from x = -5 m to past ``length_m``."""
    if terrain not in TERRAINS:
        raise BadRequest(
            f"unknown terrain {terrain!r}; expected one of {', '.join(TERRAINS)}", terrain=terrain
        )
    patches = _flat_layout(terrain, length_m, rng, relief.slope_share)
    return _raise(patches, rng, relief) if relief.geometric else patches


def _raise(patches: list[Patch], rng: np.random.Generator, relief: Relief) -> list[Patch]:
    """Turn the slopes along x into ramps and add steps; heights join up at every boundary."""
    out, z = [], 0.0
    for i, p in enumerate(patches):
        if i > 0 and p.x0 >= 2.0 and rng.random() < relief.step_share:
            z += float(rng.choice([-1.0, 1.0]) * rng.uniform(*relief.step_m))
        q = dataclasses.replace(p, pitch=0.0, z0=z, ramp=p.pitch)
        out.append(q)
        z = q.z_at(q.x1)
    return out


def _flat_layout(
    terrain: str, length_m: float, rng: np.random.Generator, slope_share: float
) -> list[Patch]:
    patches, x = [], -5.0
    while x < length_m + 5:
        size = float(rng.uniform(3.0, 9.0))
        if terrain == "mixed":
            surface = str(rng.choice(list(_MIX), p=list(_MIX.values())))
            # No slope steeper than the surface can hold at rest, else the robot just slides.
            steepest = min(0.12, 0.5 * np.arctan(SURFACES[surface]))
            sloped = rng.random() < slope_share
            pitch = float(rng.uniform(-steepest, steepest)) if sloped else 0.0
            roll = float(rng.uniform(-0.6 * steepest, 0.6 * steepest)) if sloped else 0.0
        else:
            surface = "dry_rock" if terrain == "flat_rock" else terrain
            pitch = roll = 0.0
        if x < 2.0:
            surface, pitch, roll = "dry_rock", 0.0, 0.0  # start on firm level ground
        if terrain == "mixed" and surface in _SMALL:
            size = float(rng.uniform(*_SMALL[surface]))  # ice and mud come in small patches
        patches.append(Patch(x, x + size, surface, SURFACES[surface], pitch, roll))
        x += size
    return patches


def add_to_spec(spec, patches: list[Patch]) -> None:
    """Add one box geom per patch to the spec's world, its top at z = 0."""
    # here, not at the top: keeps MuJoCo out of start-up
    import mujoco

    for i, p in enumerate(patches):
        half = 0.05 if p.z0 == 0.0 and p.ramp == 0.0 else 0.15  # deep enough under a step
        c, s = float(np.cos(p.ramp)), float(np.sin(p.ramp))
        xm = (p.x0 + p.x1) / 2
        # the top face's centre is on the ground line; the box hangs below it along its normal
        centre = [xm + half * s, 0.0, p.z_at(xm) - half * c]
        spec.worldbody.add_geom(
            name=f"patch{i}_{p.surface}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[(p.x1 - p.x0) / 2 / c, 60.0, half],
            pos=centre,
            quat=[float(np.cos(-p.ramp / 2)), 0.0, float(np.sin(-p.ramp / 2)), 0.0],
            friction=[p.friction, 0.02, 0.01],
            priority=2,
            condim=6,
            solref=[SOFT.get(p.surface, 0.004), 1.0],
            solimp=[0.015, 1.0, 0.036, 0.5, 2.0],
            rgba=[*_COLORS[p.surface], 1.0],
        )


def patch_at(patches: list[Patch], x: float) -> Patch:
    for p in patches:
        if p.x0 <= x < p.x1:
            return p
    return patches[-1] if x >= patches[-1].x1 else patches[0]


def ground_z(patches: list[Patch], x: float) -> float:
    """Height of the ground [m] under ``x``."""
    return patch_at(patches, x).z_at(x)
