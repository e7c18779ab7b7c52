"""A replay session: one review item (with context) shown by a viser server on loopback.

Each browser that connects gets its own robot and controls (viser per-client handles).
The session holds one time cursor shared with the review page: the page moves it through
:meth:`ReplaySession.set_cursor`; playing or scrubbing in viser calls the listeners.
"""

from __future__ import annotations

import socket
import threading
import time
import uuid
from collections.abc import Callable

import numpy as np
from typing_extensions import TypedDict

from prepare.detect import range_tracks
from prepare.ingest import StoredArrays
from prepare.records import Ns, record
from prepare.replay._camera import follow, framing, moved_by_user, robot_points
from prepare.replay._guard import guard, release
from prepare.replay._gui import build_controls
from prepare.replay._scene import SpotScene
from prepare.robot.joints import DEFAULT_ROBOT, efforts, positions
from prepare.robot.kinematics import feet_in_world
from prepare.robot.spot import load_robot, robot_geometry

CONTEXT_NS = 2_000_000_000  # shown before and after the item
FPS = 30
TRAIL_NS = 500_000_000


@record()
class ItemRange(TypedDict):
    """The review item a session replays, half-open in nanoseconds."""

    start_ns: Ns
    end_ns: Ns


@record()
class Framing(TypedDict):
    """Where the robot (body and feet) falls in one client's 3D view, by the camera that
    client reports: its box's share of the view's height and width, and its centre (0..1
    from the top left)."""

    client: int
    height_share: float
    width_share: float
    centre_x: float
    centre_y: float


@record()
class ReplayState(TypedDict):
    """An open 3D replay as the page sees it: its viser view is served under ``view``;
    ``framing`` has one entry per connected client whose view has been drawn."""

    id: str
    run_id: int
    port: int
    view: str
    item: ItemRange
    start_ns: Ns
    end_ns: Ns
    cursor_ns: Ns
    playing: bool
    has_odometry: bool
    clients: int
    framing: list[Framing]


def _effort_scale(effort: np.ndarray) -> np.ndarray:
    """Per joint, the 99th percentile of |effort| in the range, so a joint's colour says
    "near its own peak here", whatever the robot's torque units."""
    if not len(effort):
        return np.ones(effort.shape[1])
    mag = np.abs(effort)
    with np.errstate(all="ignore"):
        # nanpercentile goes column by column in Python; only a log with gaps needs it
        scale = (
            np.nanpercentile(mag, 99, axis=0)
            if np.isnan(mag).any()
            else np.percentile(mag, 99, axis=0)
        )
    return np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)


def _base_pose(arrays: StoredArrays, t_ns: np.ndarray) -> np.ndarray | None:
    """The odometry's pose (N, 7) at ``t_ns``, or None for a log without odometry."""
    base_t = np.asarray(arrays.base_t_ns)
    if len(base_t) < 2 or not len(t_ns):
        return None if len(base_t) < 2 else np.zeros((0, 7))
    near = arrays.odometry_near(int(t_ns[0]), int(t_ns[-1]))
    base, bt = np.asarray(arrays.base_pose[near], float), base_t[near]
    pose = np.column_stack([np.interp(t_ns, bt, base[:, c]) for c in range(7)])
    pose[:, 3:] /= np.linalg.norm(pose[:, 3:], axis=1, keepdims=True).clip(1e-12)
    return pose


class ReplayData:
    """Raw-rate joints, base pose and foot speeds of one time range. Times int64 ns."""

    def __init__(
        self, arrays: StoredArrays, start_ns: int, end_ns: int, robot: str = DEFAULT_ROBOT
    ) -> None:
        # the feet are coloured by the cue the review page plots beside the view
        self.robot = robot
        cues = range_tracks(arrays, start_ns, end_ns, robot)
        self.t_ns = cues.t_ns.copy()
        self.foot_speed = np.nan_to_num(cues.speed)
        raw = np.asarray(arrays.raw_values[cues.index], float)
        self.joints = positions(raw).copy()
        self.effort = efforts(raw).copy()
        self.effort_scale = _effort_scale(self.effort)
        self.base = _base_pose(arrays, self.t_ns)
        self.has_odometry = self.base is not None
        stand = load_robot(robot).home_height_m
        nominal = np.tile([0.0, 0.0, stand, 1.0, 0.0, 0.0, 0.0], (len(self.t_ns), 1))
        self.feet = feet_in_world(
            robot_geometry(robot), self.joints, self.base if self.base is not None else nominal
        )

    def index(self, t_ns: int) -> int:
        return int(
            np.clip(np.searchsorted(self.t_ns, t_ns, side="right") - 1, 0, len(self.t_ns) - 1)
        )


class ReplaySession:
    """One review item (with context) on its own viser server on loopback: a robot and
    controls per connected client, one time cursor shared with the review page."""

    def __init__(
        self,
        *,
        run_id: int,
        data: ReplayData,
        item: tuple[int, int],
        onset_ns: int | None = None,
        host: str = "127.0.0.1",
        port: int = 0,
    ) -> None:
        self.id = uuid.uuid4().hex[:12]
        self.owner = ""  # the user who opened it; only they may use it
        self.run_id, self.data, self.item, self.onset_ns = run_id, data, item, onset_ns
        self.cursor_ns = int(data.t_ns[0])
        self.playing, self.speed, self.loop = False, 1.0, True
        self.listeners: list[Callable[[int, str], None]] = []
        self.role = ""  # the owner's role, whose share of the server's sessions it takes
        # last_used: any request (the reaper's "no page uses it"); last_action: a user's, which
        # pauses an unused page and picks the session a user's new page takes over
        self.last_used = self.last_action = time.monotonic()
        self.server, self.relay_secret = _guarded_viser(host, port)
        # the page has the playback controls: viser's panel stays a bar, out of the view
        self.server.gui.configure_theme(
            control_width="small", show_logo=False, show_share_button=False
        )
        self.server.gui.main_panel.minimize()
        # Cheap to draw in software WebGL (30 frames/s headless): no environment map, no
        # shadows, a 10 m grid under the part of the walk this session shows.
        self.server.scene.configure_environment_map(hdri=None)
        self.server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        centre = data.base[:, :2].mean(axis=0) if data.base is not None else np.zeros(2)
        self.server.scene.add_grid(
            "/floor",
            width=10.0,
            height=10.0,
            cell_size=0.5,
            shadow_opacity=0.0,
            position=(*centre, 0.0),
        )
        self.clients: dict[int, dict] = {}
        self._lock = threading.Lock()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play_loop, daemon=True)
        self._thread.start()

    def load(
        self, *, run_id: int, data: ReplayData, item: tuple[int, int], onset_ns: int | None = None
    ) -> None:
        """Show another item in the same session (no new server, no page reload)."""
        self.playing = False
        self.touch()  # the page moved on: a label, or the next item
        robot_changed = data.robot != self.data.robot
        self.run_id, self.data, self.item, self.onset_ns = run_id, data, item, onset_ns
        with self._lock:
            states = list(self.clients.values())
        for state in states:
            if robot_changed:  # another robot's run: its own bodies
                state["scene"].remove()
                state["scene"] = SpotScene(state["client"].scene, load_robot(data.robot))
            state["gui"].retarget(self)
            state.pop("last_base", None)
        self.set_cursor(max(int(data.t_ns[0]), item[0]), source="open")

    @property
    def port(self) -> int:
        return self.server.get_port()

    def _disconnect(self, client) -> None:
        self.clients.pop(client.client_id, None)

    def _connect(self, client) -> None:
        scene = SpotScene(client.scene, load_robot(self.data.robot))
        state = {"client": client, "scene": scene, "gui": build_controls(client, self)}
        with self._lock:
            self.clients[client.client_id] = state
        client.camera.on_update(lambda _cam: self._camera_moved(state))
        self._draw_one(state)

    def _camera_moved(self, state: dict) -> None:
        if moved_by_user(state["client"], state):
            self.touch()

    def touch(self) -> None:
        """A user acted (camera, cursor, playback, a label): the session is in use."""
        self.last_used = self.last_action = time.monotonic()

    def set_cursor(self, t_ns: int, *, source: str = "page", action: bool = True) -> None:
        """Move the shared cursor (clamped to the data) and redraw every client; ``action``
        False for playback's own steps, which are no user's action."""
        if action:
            self.touch()
        self.cursor_ns = int(np.clip(t_ns, self.data.t_ns[0], self.data.t_ns[-1]))
        self._draw()
        for listener in list(self.listeners):
            listener(self.cursor_ns, source)

    def step(self, ticks: int) -> None:
        i = np.clip(self.data.index(self.cursor_ns) + ticks, 0, len(self.data.t_ns) - 1)
        self.set_cursor(int(self.data.t_ns[i]), source="viser")

    def _draw(self) -> None:
        with self._lock:
            states = list(self.clients.values())
        for state in states:
            self._draw_one(state)

    def _draw_one(self, state: dict) -> None:
        d, i = self.data, self.data.index(self.cursor_ns)
        lo = d.index(self.cursor_ns - TRAIL_NS)
        client = state["client"]
        state["frame"] = state.get("frame", 0) + 1
        trail = d.feet[lo : i + 1] if not self.playing or state["frame"] % 3 == 0 else None
        with client.atomic():
            state["scene"].update(
                d.joints[i],
                None if d.base is None else d.base[i],
                d.foot_speed[i],
                effort=d.effort[i],
                effort_scale=d.effort_scale,
                trail=trail,
            )
            state["gui"].show(self)
            base = state["scene"].base_position
            if state.get("follow", True):
                follow(client, base, state)
            state["points"] = robot_points(base, d.feet[i])

    def _play_loop(self) -> None:
        while not self._stop.wait(1 / FPS):
            if not self.playing:
                continue
            nxt = self.cursor_ns + int(self.speed * 1e9 / FPS)
            if nxt > self.data.t_ns[-1]:
                if not self.loop:
                    self.playing = False
                    continue
                nxt = int(self.data.t_ns[0])
            self.set_cursor(nxt, source="viser", action=False)

    def state(self, view: str) -> ReplayState:
        """The session as the page sees it, its viser view relayed under ``view``."""
        return ReplayState(
            id=self.id,
            run_id=self.run_id,
            port=self.port,
            view=view,
            item=ItemRange(start_ns=self.item[0], end_ns=self.item[1]),
            start_ns=int(self.data.t_ns[0]),
            end_ns=int(self.data.t_ns[-1]) + 1,
            cursor_ns=self.cursor_ns,
            playing=self.playing,
            has_odometry=self.data.has_odometry,
            clients=len(self.clients),
            framing=self.framing(),
        )

    def framing(self) -> list[Framing]:
        """Where the robot falls in each connected client's view (see
        :func:`prepare.replay._camera.framing`), for the page and its tests."""
        with self._lock:
            states = list(self.clients.values())
        out = []
        for state in states:
            seen = framing(state["client"], state["points"]) if "points" in state else None
            if seen is not None:
                out.append(
                    Framing(
                        client=state["client"].client_id,
                        height_share=seen["height_share"],
                        width_share=seen["width_share"],
                        centre_x=seen["centre_x"],
                        centre_y=seen["centre_y"],
                    )
                )
        return out

    def close(self) -> None:
        self._stop.set()
        port = self.port
        self.server.stop()
        release(port)


def _guarded_viser(host: str, port: int):
    """A viser server on ``port`` (0: a free one) that answers the relay only
    (:mod:`prepare.replay._guard`), and the relay's secret. viser takes the next port when
    its own is busy, which would be unguarded: then it is stopped and another port tried."""
    # here, not at the top: keeps viser out of start-up
    import viser

    for _ in range(5):
        want = port or _free_port(host)
        secret = guard(want)  # before viser binds it
        server = viser.ViserServer(host=host, port=want, verbose=False)
        if server.get_port() == want:
            return server, secret
        server.stop()
        release(want)
    raise RuntimeError(f"viser would not bind the port it was given ({want}) on {host}")


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]
