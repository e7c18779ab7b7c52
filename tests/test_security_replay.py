"""Issue 18's replay and upload findings: replay sessions owned, bounded, reaped and
relayed through the app's origin; upload fields capped, partial uploads swept, the label
import capped as it streams."""

import time

import pytest
from helpers import as_user, local_client, token

from prepare.api import create_app

# -- 4 and 5. replay sessions: owned, bounded, reaped, and relayed through the app --------


def _window(run) -> dict:
    """The first second of a run, as a replay session's body."""
    return {"run_id": run.id, "start_ns": run.start_ns, "end_ns": run.start_ns + 10**9}


@pytest.fixture
def replay_run(db, settings, make_mcap):
    from prepare.ingest import ingest_file

    return ingest_file(db, settings, make_mcap(400)).run


@pytest.mark.slow
def test_replay_sessions_belong_to_their_user_and_are_capped(settings, db, replay_run, monkeypatch):
    from prepare import replay

    monkeypatch.setattr(replay, "MAX_SESSIONS", 4)
    body = _window(replay_run)
    app = create_app(settings)
    clients = {
        n: local_client(app, headers={"Authorization": f"Bearer {token(settings, r, n)}"})
        for n, r in (("ann1", "annotator"), ("ann2", "annotator"), ("boss", "lead"))
    }
    with clients["ann1"] as ann1, clients["ann2"] as ann2, clients["boss"] as boss:
        mine = [ann1.post("/api/replay/sessions", json=body) for _ in range(3)]
        assert [r.status_code for r in mine] == [201] * 3
        # a fourth page of the same user takes over the session they acted on least
        # recently: a moved cursor counts, a page's polling (GET) does not
        ids = [r.json()["id"] for r in mine]
        cursor = {"t_ns": body["start_ns"]}
        assert ann1.post(f"/api/replay/sessions/{ids[0]}/cursor", json=cursor).status_code == 200
        assert ann1.post(f"/api/replay/sessions/{ids[2]}/cursor", json=cursor).status_code == 200
        ann1.get(f"/api/replay/sessions/{ids[1]}")
        fourth = ann1.post("/api/replay/sessions", json=body)
        assert fourth.status_code == 201, fourth.text
        assert ann1.get(f"/api/replay/sessions/{ids[1]}").status_code == 404
        assert ann1.get(f"/api/replay/sessions/{ids[0]}").status_code == 200
        mine = [mine[0], mine[2], fourth]
        sid = mine[0].json()["id"]
        for other in (ann2, boss):
            assert other.get(f"/api/replay/sessions/{sid}").status_code == 404
            assert other.delete(f"/api/replay/sessions/{sid}").status_code == 404
            assert other.get(f"/api/replay/sessions/{sid}/view/").status_code == 404
        assert ann2.post("/api/replay/sessions", json=body).status_code == 201
        full = boss.post("/api/replay/sessions", json=body)
        assert full.status_code == 429 and "the most the server holds" in full.text
        # the owner gets viser's client through the app, with the viewer's own CSP
        page = ann1.get(f"/api/replay/sessions/{sid}/view/")
        assert page.status_code == 200 and "<html" in page.text.lower()
        assert "frame-ancestors 'self'" in page.headers["content-security-policy"]
        assert ann1.delete(f"/api/replay/sessions/{sid}").status_code == 200
        assert ann1.post("/api/replay/sessions", json=body).status_code == 201
        anonymous = local_client(app)
        assert anonymous.get(f"/api/replay/sessions/{sid}/view/").status_code == 401


def test_the_reaper_closes_idle_sessions_without_a_new_one_opening(settings, db, replay_run):
    from prepare.replay import ReplayManager

    m = ReplayManager(settings)
    try:
        s = m.open(
            db,
            **_window(replay_run),
            owner="ann1",
        )
        s.last_used -= 601  # ten minutes and a second without use
        m.start_reaper(every_s=0.05)
        deadline = time.monotonic() + 5
        while m.sessions and time.monotonic() < deadline:
            time.sleep(0.05)
        assert m.sessions == {}
    finally:
        m.close_all()


@pytest.mark.slow
def test_each_role_holds_at_most_its_share_of_the_replay_sessions(
    settings, db, replay_run, monkeypatch
):
    """Issue 30 item 11: seven annotators could hold all 20 sessions; now a lead still gets
    one when the annotators' share is full."""
    from prepare import replay

    monkeypatch.setattr(replay, "ROLE_SHARE", {"annotator": 2, "lead": 1, "admin": 1})
    m = replay.ReplayManager(settings)
    kw = _window(replay_run)
    try:
        m.open(db, owner="ann1", role="annotator", **kw)
        m.open(db, owner="ann2", role="annotator", **kw)
        for who in ("ann3", "ann1"):  # ann1 is under their own cap of 3, not the role's
            with pytest.raises(replay.TooManyRequests, match="role 'annotator'"):
                m.open(db, owner=who, role="annotator", **kw)
        assert m.open(db, owner="boss", role="lead", **kw).role == "lead"
        with pytest.raises(replay.TooManyRequests, match="role 'lead'"):
            m.open(db, owner="boss2", role="lead", **kw)
    finally:
        m.close_all()


def test_a_session_with_its_page_open_but_no_user_action_is_paused(settings, db, replay_run):
    """Issue 30 item 11: a viewer connected kept a session for ever; now PREPARE_REPLAY_IDLE_S
    without a user action ends it, and its page is told it is paused. Playback's own steps
    are no action; a cursor move is."""
    from prepare.replay import ReplayManager

    m = ReplayManager(settings)
    try:
        s = m.open(
            db,
            **_window(replay_run),
            owner="ann1",
        )
        told = []
        s.listeners.append(lambda t, why: told.append(why))
        acted = s.last_action
        s.playing = True
        time.sleep(0.2)
        s.playing = False
        assert s.last_action == acted and s.cursor_ns > s.data.t_ns[0]
        s.set_cursor(int(s.data.t_ns[5]))
        assert s.last_action > acted
        s.clients[99] = {}  # a viewer is connected (after the draws above: it draws nothing)
        s.last_action -= settings.replay_idle_s - 5  # 5 s short of the limit: kept
        m.close_idle()
        assert s.id in m.sessions
        s.last_action -= 10
        m.close_idle()
        assert m.sessions == {} and told[-1].startswith("closed: paused:")
        assert "click to resume" in told[-1]
    finally:
        m.close_all()


@pytest.mark.slow
def test_the_relayed_viser_websocket_speaks_to_its_session(settings, db, replay_run):
    app = create_app(settings)
    with local_client(
        app, headers={"Authorization": f"Bearer {token(settings, 'annotator')}"}
    ) as c:
        s = c.post("/api/replay/sessions", json=_window(replay_run)).json()
        import viser

        with c.websocket_connect(
            f"ws://127.0.0.1:8000{s['view'].rstrip('/')}",
            subprotocols=[f"viser-v{viser.__version__}"],
        ) as ws:
            assert ws.accepted_subprotocol == f"viser-v{viser.__version__}"
            first = ws.receive_bytes()  # viser's msgpack messages come through
            assert len(first) > 0
        until = time.monotonic() + 5
        while (
            c.get(f"/api/replay/sessions/{s['id']}").json()["clients"] and time.monotonic() < until
        ):
            time.sleep(0.05)
        assert c.get(f"/api/replay/sessions/{s['id']}").json()["clients"] == 0


@pytest.mark.slow
def test_the_viser_port_itself_answers_the_relay_only(settings, db, replay_run):
    """Issue 30 item 9: a page that rebinds a name to loopback reaches viser's own port; it
    gets 403 for the page and the websocket, whatever its Host and Origin."""
    import asyncio
    import urllib.error
    import urllib.request
    from concurrent.futures import ThreadPoolExecutor

    import viser
    from websockets.asyncio.client import connect
    from websockets.exceptions import InvalidStatus

    from prepare.replay import RELAY_HEADER

    app = create_app(settings)
    with local_client(
        app, headers={"Authorization": f"Bearer {token(settings, 'annotator')}"}
    ) as c:
        made = c.post("/api/replay/sessions", json=_window(replay_run)).json()
        session = app.state.replay.get(made["id"])
        port = session.port
        direct = urllib.request.Request(
            f"http://127.0.0.1:{port}/", headers={"Host": "evil.example"}
        )
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(direct, timeout=5)
        assert refused.value.code == 403
        wrong = urllib.request.Request(
            f"http://127.0.0.1:{port}/", headers={RELAY_HEADER: "guessed"}
        )
        with pytest.raises(urllib.error.HTTPError):
            urllib.request.urlopen(wrong, timeout=5)

        async def socket(headers):
            async with connect(
                f"ws://127.0.0.1:{port}",
                subprotocols=[f"viser-v{viser.__version__}"],
                additional_headers=headers,
                origin="http://evil.example",
            ) as ws:
                return len(await ws.recv())

        def run(coro):  # a loop of its own: the browser tests leave one running in this thread
            with ThreadPoolExecutor(1) as pool:
                return pool.submit(asyncio.run, coro).result()

        with pytest.raises(InvalidStatus, match="403"):
            run(socket({}))
        assert run(socket({RELAY_HEADER: session.relay_secret})) > 0
        page = c.get(made["view"])  # and through the relay, the page still comes
        assert page.status_code == 200 and "<html" in page.text.lower()


# -- 11. uploads -------------------------------------------------------------------------


def test_upload_form_fields_are_capped_in_size_and_number(settings, db, make_mcap):
    lead = as_user(settings, "lead", "boss")
    log = make_mcap(50).read_bytes()
    big = lead.post(
        "/api/runs", files={"file": ("a.mcap", log)}, data={"site": "x" * (64 * 1024 + 1)}
    )
    assert big.status_code == 400 and "'site' is over 65536 bytes" in big.json()["error"]["message"]
    many = lead.post(
        "/api/runs", files={"file": ("a.mcap", log)}, data={f"f{k}": "1" for k in range(17)}
    )
    assert many.status_code == 400 and "over 16 form fields" in many.json()["error"]["message"]
    assert not list((settings.data_dir / "uploads").glob("*"))  # nothing half-written


def test_partial_uploads_are_swept_at_start_up(settings, db):
    uploads = settings.data_dir / "uploads"
    uploads.mkdir(parents=True, exist_ok=True)
    (uploads / "cut.part").write_bytes(b"half a log")
    (uploads / "queued.upload").write_bytes(b"a whole log its ingest job will read")
    create_app(settings)
    assert sorted(p.name for p in uploads.iterdir()) == ["queued.upload"]


def test_the_label_import_is_refused_past_its_cap_as_it_streams(settings, db, monkeypatch):
    from prepare.api import review

    monkeypatch.setattr(review, "MAX_IMPORT_BYTES", 1000)
    lead = as_user(settings, "lead", "boss")
    declared = lead.post("/api/labels/import", content=b"x" * 1001)
    assert declared.status_code == 413 and declared.json()["error"]["code"] == "file_too_large"

    def chunks():  # no Content-Length: counted as it arrives
        for _ in range(20):
            yield b"y" * 100

    streamed = lead.post("/api/labels/import", content=chunks())
    assert streamed.status_code == 413 and "over the limit of 1000" in streamed.text
