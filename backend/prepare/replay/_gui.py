"""Per-client playback controls in the viser side panel."""

from __future__ import annotations

import time


class Controls:
    def __init__(self, client, session) -> None:
        gui = client.gui
        self.readout = gui.add_markdown("")
        self.note = gui.add_markdown(
            ""
            if session.data.has_odometry
            else "*No odometry in this log: the base is held at the nominal stance height.*"
        )
        self.play = gui.add_button("Play / pause")
        self.back = gui.add_button("Frame back")
        self.fwd = gui.add_button("Frame forward")
        self.onset = gui.add_button("Jump to onset", disabled=session.onset_ns is None)
        self.speed = gui.add_slider("Speed", min=0.1, max=2.0, step=0.1, initial_value=1.0)
        self.loop = gui.add_checkbox("Loop the item", initial_value=True)
        t0, t1 = int(session.data.t_ns[0]), int(session.data.t_ns[-1])
        self.t0 = t0
        self.time = gui.add_slider(
            "Time [s]", min=0.0, max=max((t1 - t0) / 1e9, 0.02), step=0.02, initial_value=0.0
        )
        self._quiet = False
        self._shown = 0.0

        def toggle(_e):
            session.touch()
            session.playing = not session.playing

        self.play.on_click(toggle)
        self.back.on_click(lambda _e: session.step(-1))
        self.fwd.on_click(lambda _e: session.step(1))
        self.onset.on_click(
            lambda _e: (
                session.onset_ns is not None
                and session.set_cursor(session.onset_ns, source="viser")
            )
        )
        self.speed.on_update(lambda _e: _set(session, "speed", float(self.speed.value)))
        self.loop.on_update(lambda _e: _set(session, "loop", bool(self.loop.value)))

        def scrub(_e):
            if not self._quiet:
                session.set_cursor(self.t0 + int(self.time.value * 1e9), source="viser")

        self.time.on_update(scrub)

    def retarget(self, session) -> None:
        """Follow a session that now shows another item."""
        t0, t1 = int(session.data.t_ns[0]), int(session.data.t_ns[-1])
        self.t0 = t0
        self._quiet = True
        try:
            self.time.max = max((t1 - t0) / 1e9, 0.02)
            self.time.value = 0.0
        finally:
            self._quiet = False
        self.onset.disabled = session.onset_ns is None
        self._shown = 0.0

    def show(self, session) -> None:
        # Re-rendering the panel costs the browser more than moving the robot: while playing,
        # refresh the readout at 5 Hz only.
        now = time.monotonic()
        if session.playing and now - self._shown < 0.2:
            return
        self._shown = now
        rel = (session.cursor_ns - self.t0) / 1e9
        a, b = session.item
        inside = "inside the item" if a <= session.cursor_ns < b else "context"
        self.readout.content = (
            f"**t = {rel:6.2f} s** ({inside}) · run {session.run_id} · "
            f"{'playing' if session.playing else 'paused'} ×{session.speed:g}"
        )
        self._quiet = True
        try:
            self.time.value = round(rel, 2)
        finally:
            self._quiet = False


def _set(session, name: str, value) -> None:
    session.touch()
    setattr(session, name, value)


def build_controls(client, session) -> Controls:
    return Controls(client, session)
