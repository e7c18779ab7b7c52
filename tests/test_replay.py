"""Replay: the viser scene follows MuJoCo's kinematics; sessions share one cursor with the page."""

import json
import time

import numpy as np
import pytest

from prepare.errors import PrepareError
from prepare.ingest import ingest_file
from prepare.replay import ReplayManager
from prepare.replay._scene import SHADES, SpotScene, visual_geoms
from prepare.robot.spot import load_spot


class FakeScene:
    """Records what the scene API was asked for (the real one needs a browser to show it)."""

    def __init__(self):
        self.nodes = {}

    def _add(self, name, **kw):
        node = type("Node", (), {})()
        node.__dict__.update(kw)
        self.nodes[name] = node
        return node

    def add_frame(self, name, **kw):
        return self._add(name, **kw)

    def add_mesh_simple(self, name, vertices, faces, **kw):
        return self._add(name, vertices=vertices, faces=faces, **kw)

    def add_icosphere(self, name, **kw):
        return self._add(name, **kw)

    def add_line_segments(self, name, **kw):
        return self._add(name, **kw)


@pytest.mark.slow
@pytest.mark.parametrize("source", ["menagerie", "fallback"])
def test_one_frame_per_body_and_poses_from_mj_kinematics(source):
    import mujoco

    spot = load_spot(source)
    scene = FakeScene()
    robot = SpotScene(scene, spot)
    assert len(robot.frames) == spot.model.nbody - 1
    meshes = [n for n in scene.nodes if "/g" in n]
    assert len(meshes) == len([g for g in visual_geoms(spot.model)])
    q = np.tile([0.1, 0.8, -1.4], 4)
    base = np.array([1.0, 2.0, 0.5, np.cos(0.2), 0, 0, np.sin(0.2)])
    effort = np.linspace(-20, 20, 12)
    effort[5] = np.nan
    robot.update(
        q,
        base,
        np.array([0.0, 0.2, 0.5, 1.0]),
        effort=effort,
        effort_scale=np.full(12, 20.0),
        trail=np.zeros((3, 4, 3)),
    )
    data = mujoco.MjData(spot.model)
    data.qpos[:7] = base
    data.qpos[spot.qpos_adr] = q
    mujoco.mj_kinematics(spot.model, data)
    for b, frame in robot.frames.items():
        assert np.allclose(frame.position, data.xpos[b]) and np.allclose(frame.wxyz, data.xquat[b])
    assert np.allclose([f.frame.position for f in robot.feet], data.geom_xpos[spot.foot_geom])
    shown = [[k for k, s in enumerate(f.spheres) if s.visible] for f in robot.feet]
    assert shown == [[0], [2], [SHADES - 1], [SHADES - 1]]  # still green .. fast red
    assert robot.feet[0].spheres[0].color == (60, 200, 90)
    assert robot.feet[3].spheres[SHADES - 1].color == (255, 0, 0)
    # effort balls sit on the joints (MuJoCo's joint anchors) and show |effort| / scale
    world = [
        data.xpos[b] + data.xmat[b].reshape(3, 3) @ p
        for b, p in zip(spot.model.jnt_bodyid[robot.joint_ids], spot.model.jnt_pos[robot.joint_ids])
    ]
    assert np.allclose(world, data.xanchor[robot.joint_ids])
    levels = [[k for k, s in enumerate(e.spheres) if s.visible] for e in robot.efforts]
    assert levels[0] == [SHADES - 1] and levels[11] == [SHADES - 1]  # |±20| of 20
    assert levels[5] == [SHADES]  # no effort: grey
    assert all(t.visible for t in robot.trails)


@pytest.fixture
def manager(settings):
    m = ReplayManager(settings)
    yield m
    m.close_all()


@pytest.fixture
def sim_run(db, settings, tmp_path_factory):
    from prepare.simulate import simulate

    res = simulate(minutes=0.3, seed=6, out_dir=tmp_path_factory.mktemp("rp"), jobs=1)
    return ingest_file(db, settings, res.mcap).run


@pytest.mark.slow
def test_session_cursor_steps_plays_and_tells_listeners(db, manager, sim_run):
    start = sim_run.start_ns + 5 * 10**9
    s = manager.open(db, run_id=sim_run.id, start_ns=start, end_ns=start + 10**9)
    assert s.port > 0 and s.server.get_port() == s.port
    assert s.data.t_ns[0] >= start - 2 * 10**9 - 20_000_000 and s.data.has_odometry
    heard = []
    s.listeners.append(lambda t, src: heard.append((t, src)))
    s.set_cursor(0)
    assert s.cursor_ns == s.data.t_ns[0]  # clamped into the data
    s.step(3)
    assert s.cursor_ns == s.data.t_ns[3] and heard[-1] == (int(s.data.t_ns[3]), "viser")
    s.playing, s.speed = True, 2.0
    time.sleep(0.3)
    s.playing = False
    assert s.cursor_ns > s.data.t_ns[3] + 0.2e9
    assert manager.get(s.id) is s
    manager.close(s.id)
    with pytest.raises(PrepareError):
        manager.get(s.id)


@pytest.mark.slow
def test_ranges_outside_the_run_are_refused(db, manager, sim_run):
    with pytest.raises(PrepareError, match="outside run"):
        manager.open(
            db,
            run_id=sim_run.id,
            start_ns=sim_run.end_ns + 10**10,
            end_ns=sim_run.end_ns + 2 * 10**10,
        )
    with pytest.raises(PrepareError, match="must be after"):
        manager.open(db, run_id=sim_run.id, start_ns=5, end_ns=5)


@pytest.mark.slow
def test_cursor_websocket_both_ways_under_50_ms(client, db, settings, sim_run):
    r = client.post(
        "/api/replay/sessions",
        json={
            "run_id": sim_run.id,
            "start_ns": sim_run.start_ns + 4 * 10**9,
            "end_ns": sim_run.start_ns + 5 * 10**9,
        },
    )
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    session = client.app.state.replay.get(sid)
    with client.websocket_connect(f"ws://127.0.0.1:8000/api/replay/sessions/{sid}/cursor") as ws:
        target = int(session.data.t_ns[40])
        t0 = time.perf_counter()
        ws.send_text(json.dumps({"t_ns": target, "seq": 1}))
        ack = json.loads(ws.receive_text())
        page_to_viser = time.perf_counter() - t0
        assert ack == {"ack": 1, "t_ns": target, "playing": False, "speed": 1.0}
        assert session.cursor_ns == target
        t0 = time.perf_counter()
        session.step(2)  # as if scrubbed in viser
        msg = json.loads(ws.receive_text())
        viser_to_page = time.perf_counter() - t0
        assert msg == {"t_ns": int(session.data.t_ns[42]), "source": "viser"}
        # the page's keys: a frame step, speed (clamped to 0.1-2) and play/pause
        ws.send_text(json.dumps({"step": -1, "seq": 2}))
        msg = json.loads(ws.receive_text())
        while "ack" not in msg:  # the step's own viser echo
            msg = json.loads(ws.receive_text())
        assert msg["ack"] == 2 and msg["t_ns"] == int(session.data.t_ns[41])
        ws.send_text(json.dumps({"speed": 9, "playing": True, "seq": 3}))
        msg = json.loads(ws.receive_text())
        while "ack" not in msg:
            msg = json.loads(ws.receive_text())
        assert (msg["speed"], msg["playing"]) == (2.0, True) and session.playing
        ws.send_text(json.dumps({"playing": False, "seq": 4}))
        while "ack" not in (msg := json.loads(ws.receive_text())):
            pass
        assert msg["playing"] is False and not session.playing
    assert page_to_viser < 0.05 and viser_to_page < 0.05, (page_to_viser, viser_to_page)
    assert client.delete(f"/api/replay/sessions/{sid}").json() == {"closed": sid}
    assert client.get(f"/api/replay/sessions/{sid}").status_code == 404


def test_replay_of_an_unknown_item_is_404(client):
    r = client.post("/api/replay/sessions", json={"item_id": 12345})
    assert r.status_code == 404 and r.json()["error"]["code"] == "not_found"
    assert client.post("/api/replay/sessions", json={}).status_code == 400


@pytest.mark.slow
def test_switching_items_in_an_open_session_is_quick(client, sim_run):
    start = sim_run.start_ns
    r = client.post(
        "/api/replay/sessions",
        json={"run_id": sim_run.id, "start_ns": start + 3 * 10**9, "end_ns": start + 4 * 10**9},
    )
    sid = r.json()["id"]
    t0 = time.perf_counter()
    r = client.post(
        f"/api/replay/sessions/{sid}/item",
        json={"run_id": sim_run.id, "start_ns": start + 10 * 10**9, "end_ns": start + 11 * 10**9},
    )
    elapsed = time.perf_counter() - t0
    assert r.status_code == 200, r.text
    assert r.json()["id"] == sid and r.json()["item"]["start_ns"] == start + 10 * 10**9
    assert r.json()["cursor_ns"] >= start + 10 * 10**9
    print(f"item switch {elapsed * 1000:.0f} ms")
    assert elapsed < 0.3, elapsed


@pytest.mark.slow
def test_a_read_scope_token_follows_the_cursor_and_cannot_move_it(settings, db, sim_run):
    from helpers import local_client

    from prepare import auth
    from prepare.api import create_app

    user, _ = auth.create_user(db, "reader", "lead", password="test password 12")
    full = auth.new_token(db, user["id"], "full")[1]
    read = auth.new_token(db, user["id"], "read", scope="read")[1]
    app = create_app(settings)
    with local_client(app, headers={"Authorization": f"Bearer {full}"}) as owner:
        body = {
            "run_id": sim_run.id,
            "start_ns": sim_run.start_ns + 4 * 10**9,
            "end_ns": sim_run.start_ns + 5 * 10**9,
        }
        sid = owner.post("/api/replay/sessions", json=body).json()["id"]
        session = app.state.replay.get(sid)
        before = session.cursor_ns
        with local_client(app, headers={"Authorization": f"Bearer {read}"}) as reader:
            url = f"ws://127.0.0.1:8000/api/replay/sessions/{sid}/cursor"
            with reader.websocket_connect(url) as ws:
                for msg in ({"playing": True, "seq": 1}, {"t_ns": int(session.data.t_ns[40])}):
                    ws.send_text(json.dumps(msg))
                    answer = json.loads(ws.receive_text())
                    assert "scope is 'read'" in answer["error"]
                assert not session.playing and session.cursor_ns == before
                session.step(2)  # it still follows what others do
                assert json.loads(ws.receive_text())["source"] == "viser"


def test_the_camera_s_echo_of_the_server_s_moves_is_no_user_action():
    from types import SimpleNamespace

    from prepare.replay._camera import follow, moved_by_user

    cam = SimpleNamespace(position=np.array([3.0, 3.0, 3.0]), look_at=np.zeros(3))
    client, state = SimpleNamespace(camera=cam), {}

    def report(position, look_at) -> bool:  # what viser's client sends back, then asks
        cam.position, cam.look_at = np.asarray(position, float), np.asarray(look_at, float)
        return moved_by_user(client, state)

    follow(client, np.array([0.0, 0.0, 0.46]), state)  # the first frame: the framed view
    framed = (cam.position.copy(), cam.look_at.copy())
    assert not report([3.0, 3.0, 3.0], [0, 0, 0])  # the client's own view before the first echo
    assert not report(*framed)  # the echo, however late it comes
    follow(client, np.array([0.1, 0.0, 0.46]), state)  # the body walks: the camera with it
    follow(client, np.array([0.2, 0.0, 0.46]), state)
    assert not report(framed[0] + [0.1, 0, 0], framed[1] + [0.1, 0, 0])  # an older echo, late
    assert report(framed[0] + [0.5, 0.2, 0], framed[1] + [0.2, 0, 0])  # an orbit


class _Removable(FakeScene):
    """A scene whose nodes can be removed, as viser's can."""

    def _add(self, name, **kw):
        node = super()._add(name, **kw)
        node.remove = lambda name=name: self.nodes.pop(name, None)
        return node


def test_a_go1_is_drawn_from_its_own_model():
    import mujoco

    from prepare.robot.spot import load_robot

    go1 = load_robot("unitree_go1")
    scene = _Removable()
    robot = SpotScene(scene, go1)
    assert any(n.startswith("/spot/FL_calf/g") for n in scene.nodes)  # Go1's bodies, meshed
    assert len(robot.frames) == go1.model.nbody - 1
    q = np.tile([0.05, 0.9, -1.8], 4)
    robot.update(q, None, np.zeros(4), effort=np.zeros(12), effort_scale=np.ones(12))
    data = mujoco.MjData(go1.model)
    data.qpos[:7] = [0, 0, go1.home_height_m, 1, 0, 0, 0]
    data.qpos[go1.qpos_adr] = q
    mujoco.mj_kinematics(go1.model, data)
    assert np.allclose([f.frame.position for f in robot.feet], data.geom_xpos[go1.foot_geom])
    robot.remove()
    assert not [n for n in scene.nodes if n.startswith("/spot/")]


def test_a_pose_sent_while_the_camera_report_is_read_breaks_nothing():
    """The playback thread appends the poses it sends while viser's thread reads them for a
    camera report (seen in bench/ui.py: "deque mutated during iteration")."""
    import collections
    from types import SimpleNamespace

    from prepare.replay._camera import moved_by_user

    sent: collections.deque = collections.deque(maxlen=16)

    class Sending:  # a pose whose comparison lets the other thread send one more
        def __array__(self, dtype=None, copy=None):
            sent.append((np.ones(3), np.ones(3)))
            return np.full(3, 9.0)

    sent.extend([(Sending(), Sending()), (np.zeros(3), np.zeros(3))])
    cam = SimpleNamespace(position=np.zeros(3), look_at=np.zeros(3))
    assert moved_by_user(SimpleNamespace(camera=cam), {"camera_sent": sent}) is False
