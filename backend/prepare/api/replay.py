"""Routes for replay sessions and the shared time cursor (a websocket)."""

from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter, Request, Response, WebSocket, WebSocketDisconnect
from pydantic import BaseModel

from prepare.api._viewer import fetch, relay
from prepare.api.deps import Annotator, DbDep
from prepare.api.schemas import Closed, Cursor
from prepare.errors import BadRequest, PrepareError
from prepare.records import JsonInt
from prepare.replay import ReplaySession, ReplayState
from prepare.review import get_item

router = APIRouter(prefix="/api/replay", tags=["replay"])


class SessionIn(BaseModel):
    item_id: JsonInt | None = None
    run_id: JsonInt | None = None
    start_ns: JsonInt | None = None
    end_ns: JsonInt | None = None
    onset_ns: JsonInt | None = None


class CursorIn(BaseModel):
    t_ns: JsonInt


def _describe(session: ReplaySession) -> ReplayState:
    return session.state(view=f"/api/replay/sessions/{session.id}/view/")


@router.post("/sessions", status_code=201, summary="Open a 3D replay of an item or a range")
def open_session(body: SessionIn, user: Annotator, request: Request, db: DbDep) -> ReplayState:
    run_id, start, end = _target(db, body)
    session = request.app.state.replay.open(
        db,
        run_id=run_id,
        start_ns=start,
        end_ns=end,
        onset_ns=body.onset_ns,
        owner=user["username"],
        role=user["role"],
    )
    return _describe(session)


@router.post("/sessions/{session_id}/item", summary="Show another item in an open replay")
def load_item(
    session_id: str, body: SessionIn, user: Annotator, request: Request, db: DbDep
) -> ReplayState:
    run_id, start, end = _target(db, body)
    session = request.app.state.replay.load(
        db,
        session_id,
        run_id=run_id,
        start_ns=start,
        end_ns=end,
        onset_ns=body.onset_ns,
        owner=user["username"],
    )
    return _describe(session)


def _target(db, body: SessionIn) -> tuple[int, int, int]:
    if body.item_id is not None:
        item = get_item(db, body.item_id)
        return item["run_id"], item["start_ns"], item["end_ns"]
    run_id, start, end = body.run_id, body.start_ns, body.end_ns
    if run_id is not None and start is not None and end is not None:
        return run_id, start, end
    raise BadRequest("give an item_id, or a run_id with start_ns and end_ns")


@router.get("/sessions/{session_id}", summary="A replay session's state")
def get_session(session_id: str, user: Annotator, request: Request) -> ReplayState:
    return _describe(request.app.state.replay.get(session_id, user["username"]))


@router.post("/sessions/{session_id}/cursor", summary="Move the replay's time cursor")
def move_cursor(session_id: str, body: CursorIn, user: Annotator, request: Request) -> Cursor:
    session = request.app.state.replay.get(session_id, user["username"])
    session.set_cursor(body.t_ns, source="page")
    return Cursor(cursor_ns=session.cursor_ns)


@router.delete("/sessions/{session_id}", summary="Close a replay session")
def close_session(session_id: str, user: Annotator, request: Request) -> Closed:
    request.app.state.replay.get(session_id, user["username"])
    request.app.state.replay.close(session_id)
    return Closed(closed=session_id)


def _control(session, msg: dict) -> None:
    """The page's keys: ``{"playing": bool}`` and ``{"speed": 0.1..2}`` (J/K/L, Space)."""
    if CONTROLS & msg.keys():
        session.touch()
    if isinstance(msg.get("playing"), bool):
        session.playing = msg["playing"]
    speed = msg.get("speed")
    if isinstance(speed, (int, float)) and not isinstance(speed, bool):
        session.speed = float(min(2.0, max(0.1, speed)))


async def _apply(session, msg: dict) -> dict:
    """Carry out one page message; the ack carries the session's state after it."""
    if isinstance(msg.get("t_ns"), int):
        await asyncio.to_thread(session.set_cursor, msg["t_ns"], source="page")
    elif isinstance(msg.get("step"), int):
        await asyncio.to_thread(session.step, max(-1000, min(1000, msg["step"])))
    _control(session, msg)
    return {
        "ack": msg.get("seq"),
        "t_ns": session.cursor_ns,
        "playing": session.playing,
        "speed": session.speed,
    }


CONTROLS = {"t_ns", "step", "playing", "speed"}
READ_ONLY = "this API token's scope is 'read': it follows the cursor, it cannot move it"


@router.websocket("/sessions/{session_id}/cursor")
async def cursor_socket(websocket: WebSocket, session_id: str, user: Annotator) -> None:
    """Both ways: the page sends ``{"t_ns": ...}`` (or ``{"step": frames}``, ``{"playing":
    bool}``, ``{"speed": x}``) and gets an ack with the state; viser's moves come back as
    ``{"t_ns", "source"}``."""
    manager = websocket.app.state.replay
    try:
        session = manager.get(session_id, user["username"])
    except PrepareError as exc:
        await websocket.close(code=4404, reason=exc.message[:100])
        return
    await websocket.accept()
    # a read-scope token follows the cursor; it does not move it or start playback
    read_only = user.get("token_scope") == "read"
    loop = asyncio.get_running_loop()
    queue: asyncio.Queue = asyncio.Queue()

    def listener(t_ns: int, source: str) -> None:
        if source.startswith("closed: "):  # the session ends: the page says why
            loop.call_soon_threadsafe(queue.put_nowait, {"closed": source[8:]})
        elif source != "page":
            loop.call_soon_threadsafe(queue.put_nowait, {"t_ns": t_ns, "source": source})

    session.listeners.append(listener)

    async def pump() -> None:
        while True:
            await websocket.send_text(json.dumps(await queue.get()))

    sender = asyncio.create_task(pump())
    try:
        while True:
            msg = json.loads(await websocket.receive_text())
            if isinstance(msg, dict) and read_only and CONTROLS & msg.keys():
                await websocket.send_text(json.dumps({"ack": msg.get("seq"), "error": READ_ONLY}))
            elif isinstance(msg, dict):
                await websocket.send_text(json.dumps(await _apply(session, msg)))
    except (WebSocketDisconnect, json.JSONDecodeError):
        pass
    finally:
        sender.cancel()
        if listener in session.listeners:
            session.listeners.remove(listener)


@router.get("/sessions/{session_id}/view/{path:path}", include_in_schema=False)
async def view_files(session_id: str, path: str, user: Annotator, request: Request) -> Response:
    """The session's viser client, from its loopback server, under the app's origin: the
    browser never needs the viser port (nor can reach it)."""
    session = request.app.state.replay.get(session_id, user["username"])
    return await fetch(session.port, session.relay_secret, path, request.url.query)


@router.websocket("/sessions/{session_id}/view")
async def view_socket(websocket: WebSocket, session_id: str, user: Annotator) -> None:
    """viser's websocket, relayed to the session's loopback server for its owner only."""
    try:
        session = websocket.app.state.replay.get(session_id, user["username"])
    except PrepareError as exc:
        await websocket.close(code=4404, reason=exc.message[:100])
        return
    await relay(websocket, session.port, session.relay_secret)
