"""The Spot model in a viser scene: one frame per MuJoCo body, its visual geoms as child meshes.

Poses come from ``mj_kinematics`` and are streamed per body (never whole meshes) inside
``atomic()``, so one update moves the robot at once.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np

from prepare.robot.spot import Source, SpotModel, load_robot

SPEED_RED_MPS = 0.5  # a loaded foot this fast is drawn fully red


def _geom_mesh(model, gid: int) -> tuple[np.ndarray, np.ndarray] | None:
    # here, not at the top: keeps MuJoCo out of start-up
    import mujoco

    kind = int(model.geom_type[gid])
    g = mujoco.mjtGeom
    if kind == int(g.mjGEOM_MESH):
        mid = model.geom_dataid[gid]
        v0, nv = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        f0, nf = model.mesh_faceadr[mid], model.mesh_facenum[mid]
        return model.mesh_vert[v0 : v0 + nv].copy(), model.mesh_face[f0 : f0 + nf].copy()
    size = model.geom_size[gid]
    if kind == int(g.mjGEOM_BOX):
        corners = np.array(list(itertools.product(*[(-s, s) for s in size])))
        faces = np.array(
            [
                [0, 1, 3],
                [0, 3, 2],
                [4, 6, 7],
                [4, 7, 5],
                [0, 4, 5],
                [0, 5, 1],
                [2, 3, 7],
                [2, 7, 6],
                [0, 2, 6],
                [0, 6, 4],
                [1, 5, 7],
                [1, 7, 3],
            ]
        )
        return corners, faces
    if kind in (int(g.mjGEOM_SPHERE), int(g.mjGEOM_CAPSULE), int(g.mjGEOM_CYLINDER)):
        return _capsule(size[0], 0.0 if kind == int(g.mjGEOM_SPHERE) else size[1])
    return None


MAX_FACES = 600  # per mesh: software WebGL must still draw 30 frames/s


def decimate(vertices: np.ndarray, faces: np.ndarray, max_faces: int = MAX_FACES):
    """Vertex clustering: merge vertices on a grid that doubles until at most ``max_faces``."""
    cell, v, f = 0.004, vertices, faces
    while len(f) > max_faces and cell < 1.0:
        keys = np.floor(vertices / cell).astype(np.int64)
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        v = np.zeros((len(uniq), 3))
        np.add.at(v, inverse, vertices)
        v /= np.bincount(inverse, minlength=len(uniq))[:, None]
        f = inverse[faces]
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
        cell *= 2
    return v, f


@functools.lru_cache(maxsize=4)
def robot_meshes(robot: str, source: Source) -> tuple:
    """(geom, body, vertices, faces, colour) to draw, decimated once per model."""
    m = load_robot(robot, source).model
    out = []
    for g in visual_geoms(m):
        mesh = _geom_mesh(m, g)
        if mesh is not None:
            out.append((g, int(m.geom_bodyid[g]), *decimate(*mesh), _color(m, g)))
    return tuple(out)


def _capsule(radius: float, half: float, n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A coarse capsule along z (a sphere when ``half`` is 0)."""
    rings = []
    for k in range(n + 1):
        phi = np.pi * k / n
        z = radius * np.cos(phi) + (half if k <= n // 2 else -half)
        r = radius * np.sin(phi)
        rings.append(
            [
                (r * np.cos(a), r * np.sin(a), z)
                for a in np.linspace(0, 2 * np.pi, n, endpoint=False)
            ]
        )
    verts = np.array(rings).reshape(-1, 3)
    faces = []
    for k in range(n):
        for j in range(n):
            a, b = k * n + j, k * n + (j + 1) % n
            faces += [[a, a + n, b], [b, a + n, b + n]]
    return verts, np.array(faces)


def _color(model, gid: int) -> tuple[int, int, int]:
    mat = model.geom_matid[gid]
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[gid]
    r, g, b = (int(255 * c) for c in rgba[:3])
    return r, g, b


def visual_geoms(model) -> list[int]:
    """Geoms to draw: Menagerie's visual group (2), or every geom of a model without one."""
    groups = set(model.geom_group.tolist())
    wanted = 2 if 2 in groups else None
    return [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] > 0 and (wanted is None or model.geom_group[g] == wanted)
    ]


SHADES = 6  # colour steps of a marker; a step change is two visibility flips


def speed_level(speed: np.ndarray) -> np.ndarray:
    """(K,) loaded-foot speeds [m/s] -> (K,) shade 0 (still, green) .. SHADES-1 (red)."""
    frac = np.clip(np.nan_to_num(np.asarray(speed, float)) / SPEED_RED_MPS, 0, 1)
    return np.round(frac * (SHADES - 1)).astype(int)


def effort_level(effort: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(12,) efforts [N m] over (12,) scales -> (12,) shade; -1 where the log has no effort."""
    frac = np.clip(np.abs(np.asarray(effort, float)) / scale, 0, 1)
    return np.where(np.isnan(frac), -1, np.round(np.nan_to_num(frac) * (SHADES - 1))).astype(int)


def _ramp(low, high) -> list[tuple[int, int, int]]:
    def shade(k: int) -> tuple[int, int, int]:
        r, g, b = (int(a + (b - a) * k / (SHADES - 1)) for a, b in zip(low, high))
        return r, g, b

    return [shade(k) for k in range(SHADES)]


SPEED_COLORS = _ramp((60, 200, 90), (255, 0, 0))
EFFORT_COLORS = _ramp((70, 110, 230), (255, 140, 0))
NO_EFFORT = (150, 150, 150)


class ShadedMarker:
    """A sphere whose colour steps through a ramp by showing one of a few prebuilt spheres.

    Recolouring a viser mesh rebuilds its material and moving line or instanced geometry
    re-uploads buffers; in software WebGL either halves the frame rate. Flipping
    ``visible`` costs nothing, so each shade is its own small sphere.
    """

    def __init__(self, scene, name: str, *, radius: float, colors, position=(0.0, 0.0, 0.0)):
        self.frame = scene.add_frame(name, show_axes=False, position=position)
        self.spheres = [
            scene.add_icosphere(
                f"{name}/s{k}",
                radius=radius,
                color=c,
                subdivisions=1,
                visible=k == 0,
                cast_shadow=False,
                receive_shadow=False,
            )
            for k, c in enumerate(colors)
        ]
        self.level = 0

    def show(self, level: int) -> None:
        level = int(level) % len(self.spheres)
        if level != self.level:
            self.spheres[self.level].visible = False
            self.spheres[level].visible = True
            self.level = level


class SpotScene:
    """A robot's bodies in a viser scene (a server's or one client's), posed from joint angles.

    Aids: feet coloured by loaded-foot speed, a dotted trail of each foot, a ball on each joint
    coloured by its effort. Per frame only poses and visibility flips are sent.
    """

    TRAIL_DOTS = 6

    def __init__(self, scene, spot: SpotModel, *, prefix: str = "/spot") -> None:
        # here, not at the top: keeps MuJoCo out of start-up
        import mujoco

        self.scene, self.spot, self.prefix = scene, spot, prefix
        self.data = mujoco.MjData(spot.model)
        m = spot.model
        self.body_names = [
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(m.nbody)
        ]
        self.frames = {}
        for b in range(1, m.nbody):
            self.frames[b] = scene.add_frame(f"{prefix}/{self.body_names[b]}", show_axes=False)
        self.meshes = []
        for g, b, verts, faces, color in robot_meshes(spot.name, spot.source):
            mesh = scene.add_mesh_simple(
                f"{prefix}/{self.body_names[b]}/g{g}",
                verts,
                faces,
                color=color,
                position=m.geom_pos[g],
                wxyz=m.geom_quat[g],
                cast_shadow=False,
                receive_shadow=False,
            )
            self.meshes.append(mesh)
        self.joint_ids = np.searchsorted(m.jnt_qposadr, spot.qpos_adr)
        # effort balls ride on the joint's body at the joint's anchor: no per-frame pose
        self.efforts = [
            ShadedMarker(
                scene,
                f"{prefix}/{self.body_names[m.jnt_bodyid[j]]}/effort",
                radius=0.035,
                colors=EFFORT_COLORS + [NO_EFFORT],
                position=m.jnt_pos[j],
            )
            for j in self.joint_ids
        ]
        self.feet = [
            ShadedMarker(scene, f"{prefix}_feet/{n}", radius=0.045, colors=SPEED_COLORS)
            for n in ("fl", "fr", "hl", "hr")
        ]
        self.trails = [
            scene.add_icosphere(
                f"{prefix}_trails/{k}",
                radius=0.012,
                subdivisions=1,
                color=(250, 170, 40),
                cast_shadow=False,
                receive_shadow=False,
                visible=False,
            )
            for k in range(4 * self.TRAIL_DOTS)
        ]

    def remove(self) -> None:
        """Take the robot out of the scene, every node it added."""
        markers = [*self.efforts, *self.feet]
        spheres = [sphere for m in markers for sphere in m.spheres]
        for node in [*self.meshes, *spheres, *(m.frame for m in markers), *self.trails]:
            node.remove()
        for frame in self.frames.values():
            frame.remove()

    def pose(self, joints: np.ndarray, base: np.ndarray | None) -> np.ndarray:
        """Run forward kinematics for (12,) joints and a (7,) base pose; body world poses."""
        # here, not at the top: keeps MuJoCo out of start-up
        import mujoco

        q = self.data.qpos
        q[:] = 0
        q[:7] = base if base is not None else (0, 0, self.spot.home_height_m, 1, 0, 0, 0)
        q[self.spot.qpos_adr] = joints
        mujoco.mj_kinematics(self.spot.model, self.data)
        return self.data.xpos.copy()

    def update(
        self,
        joints: np.ndarray,
        base: np.ndarray | None,
        foot_speed: np.ndarray,
        *,
        effort: np.ndarray | None = None,
        effort_scale: np.ndarray | None = None,
        trail: np.ndarray | None = None,
    ) -> None:
        """Move every body (call inside ``server.atomic()``).

        joints (12,) rad; base (7,) ``x y z qw qx qy qz`` or None; foot_speed (4,) m/s colours
        the feet; effort (12,) N m over effort_scale (12,) colours the joints; trail (T, 4, 3)
        m: past foot positions, drawn as TRAIL_DOTS dots per foot.
        """
        self.pose(joints, base)
        for b, frame in self.frames.items():
            frame.position = self.data.xpos[b]
            frame.wxyz = self.data.xquat[b]
        for marker, pos, level in zip(
            self.feet, self.data.geom_xpos[self.spot.foot_geom], speed_level(foot_speed)
        ):
            marker.frame.position = pos
            marker.show(level)
        if effort is not None:
            scale = np.ones(12) if effort_scale is None else effort_scale
            for marker, level in zip(self.efforts, effort_level(effort, scale)):
                marker.show(level)
        if trail is not None and len(trail) >= 1:
            pick = np.linspace(0, len(trail) - 1, self.TRAIL_DOTS).round().astype(int)
            dots = np.asarray(trail)[pick].transpose(1, 0, 2).reshape(-1, 3)
            for dot, pos in zip(self.trails, dots):
                dot.position = pos
                if not dot.visible:
                    dot.visible = True

    @property
    def base_position(self) -> np.ndarray:
        return self.data.xpos[self.spot.base_body].copy()
