"""The online slip predictor and the safe-mode switch, for the robot's computer.

Needs numpy and onnxruntime only (plus the numpy-only :mod:`prepare.features` and
:mod:`prepare.robot.kinematics`, the very feature code the model was trained with)::

    pred = SlipPredictor.load("m0003/")            # model.onnx + card.json
    out = pred.push(t_ns, values)                   # (36,) in card["spec"]["signals"] order
    out.p_slip, out.mode, out.events                # None until the history is full

Samples may come at any rate; they are resampled onto the tick clock exactly as ingest
does (ticks every ``clock_ns`` from the first stamp, linear interpolation, no tick across a
gap longer than ``max_gap_ns``). p_slip is "not ready" (None) until the model's whole history
is valid: after start and after a gap, for ``history`` ticks. A sample with NaN or inf is
dropped, as ingest drops it: its answer is "not ready" and the next sample interpolates across
it (so a run of them is a gap).

p_slip is the forest's vote share mapped through the card's calibration (see
:mod:`prepare.calibration`), so 0.5 means even odds. Safe mode starts above the card's
``threshold`` (its recommendation, the best event F in validation) unless given another.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from prepare.calibration import PAPER_THRESHOLD, from_card
from prepare.errors import PredictorError
from prepare.features import (
    DepartureStep,
    FeatureSpec,
    last_row_index,
    leg_geometry,
    spec_geometry,
)
from prepare.footcue import CueStream

MAX_GAP_NS = 500_000_000  # ingest's default PREPARE_MAX_GAP_MS


@dataclasses.dataclass(frozen=True)
class ModeChange:
    t_ns: int
    mode: str  # "normal" or the safe gait
    cause: str


SAFE_GAITS = ("crawl", "amble")  # the paper's: three feet always down, or one foot at a time
SAFE_HOLD_NS = 60_000_000_000  # the paper's 60 s in the safe gait after a predicted slip


class SafeMode:
    """p_slip > threshold switches to ``safe_gait`` for ``hold_ns``; each further slip
    extends the hold; after a quiet hold the robot walks normally again."""

    def __init__(
        self, *, threshold: float = 0.5, safe_gait: str = "crawl", hold_ns: int = SAFE_HOLD_NS
    ) -> None:
        if safe_gait not in SAFE_GAITS:
            raise PredictorError(f"safe_gait {safe_gait!r}; expected {' or '.join(SAFE_GAITS)}")
        if not 0 < threshold < 1 or hold_ns <= 0:
            raise PredictorError(f"threshold {threshold} must be in (0, 1), hold_ns {hold_ns} > 0")
        self.threshold, self.safe_gait, self.hold_ns = threshold, safe_gait, hold_ns
        self.mode: str = "normal"
        self.until_ns: int | None = None  # the end of the safe-gait hold

    def update(self, t_ns: int, p_slip: float | None) -> list[ModeChange]:
        events = []
        if self.until_ns is not None and t_ns >= self.until_ns:
            self.mode, self.until_ns = "normal", None
            events.append(
                ModeChange(t_ns, "normal", f"no slip predicted for {self.hold_ns / 1e9:g} s")
            )
        if p_slip is not None and p_slip > self.threshold:
            if self.mode == "normal":
                self.mode = self.safe_gait
                events.append(
                    ModeChange(t_ns, self.safe_gait, f"p_slip {p_slip:.2f} > {self.threshold:g}")
                )
            self.until_ns = t_ns + self.hold_ns
        return events


@dataclasses.dataclass(frozen=True)
class Prediction:
    t_ns: int
    p_slip: float | None  # None: not ready (history incomplete)
    mode: str
    events: tuple[ModeChange, ...] = ()


class SlipPredictor:
    """Turns a live joint stream into p_slip and a gait mode (see the module docstring)."""

    def __init__(
        self,
        session,
        card: dict,
        *,
        safe_mode: SafeMode | None = None,
        max_gap_ns: int = MAX_GAP_NS,
    ) -> None:
        self.card = card
        self.spec = FeatureSpec.from_dict(card["spec"])
        self.session, self.input = session, session.get_inputs()[0].name
        self.geo = leg_geometry(self.spec)  # None: the spec needs no kinematics
        self.safe = safe_mode or SafeMode(threshold=card.get("threshold", PAPER_THRESHOLD))
        self._cal = from_card(card)  # None: a model from before calibration, vote share
        self.max_gap_ns = max_gap_ns
        self.n = len(self.spec.channel_names())
        # the last L ticks, each written twice (rows w and w + L), so that the window oldest
        # first is always the contiguous rows w+1 .. w+L: no copy of the history per tick
        self._len = self.spec.history + 1
        self._buf = np.full((2 * self._len, self.n), np.nan)
        self._flat, self._w = self._buf.reshape(-1), self._len - 1
        self._intact = 0  # ticks in a row with all 36 values (no gap)
        kin, cues = self.spec.kinematic, self.spec.foot_cues
        geo = spec_geometry(self.spec) if kin or cues else None
        self._dep = DepartureStep(geo, self.spec.clock_ns) if geo is not None and kin else None
        self._cue = (
            CueStream(geo, self.spec.clock_ns, self.spec.cue_version)
            if geo is not None and cues
            else None
        )
        self._cue_at = 36 + (4 if self._dep else 0)  # where the cue channels start
        self._idx = last_row_index(self.spec, self._len)
        self._io = self._bind(session)  # and the float32 feature row _row32
        self.dropped = 0
        self._last: tuple[int, np.ndarray] | None = None  # the previous sample
        self._next_tick = 0
        self.p_slip: float | None = None

    @classmethod
    def load(cls, folder: str | Path, **kwargs) -> SlipPredictor:
        """From a folder written by ``prepare models export`` (model.onnx and card.json)."""
        # here, not at the top: keeps onnxruntime out of the robot-side predictor
        import onnxruntime as ort

        folder = Path(folder)
        card = json.loads((folder / "card.json").read_text())
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = opts.inter_op_num_threads = 1  # one row: threads cost more
        sess = ort.InferenceSession(
            str(folder / "model.onnx"), opts, providers=["CPUExecutionProvider"]
        )
        return cls(sess, card, **kwargs)

    @property
    def signals(self) -> list[str]:
        return list(self.card["spec"]["signals"])

    def check_names(self, names: list[str]) -> None:
        """Refuse a stream whose signal names or order differ from the model's."""
        if list(names) != self.signals:
            diff = next(
                i for i, (a, b) in enumerate(zip(list(names) + [None] * 36, self.signals)) if a != b
            )
            raise PredictorError(
                f"signal {diff} is {list(names)[diff : diff + 1]}, the model "
                f"expects {self.signals[diff]!r} ({len(self.signals)} signals "
                "in the card's order)"
            )

    def push(self, t_ns: int, values) -> Prediction:
        """One joint sample at ``t_ns`` [ns]: (36,) position [rad], velocity [rad/s], effort
        [N m] of the 12 joints. Returns p_slip of the newest tick."""
        x = np.asarray(values, dtype=np.float64)
        if x.shape != (36,):
            raise PredictorError(
                f"a sample must have 36 values in the card's signal order, got shape {x.shape}"
            )
        t_ns = int(t_ns)
        if not np.isfinite(x).all():
            self.dropped += 1
            return Prediction(t_ns, None, self.safe.mode)
        if self._last is not None and t_ns <= self._last[0]:
            if t_ns < self._last[0]:
                raise PredictorError(f"stamp {t_ns} is before the previous one {self._last[0]}")
            return Prediction(t_ns, self.p_slip, self.safe.mode)  # duplicate stamp: kept first
        ticked = self._advance(t_ns, x)
        if ticked:
            self.p_slip = self._predict()
        events = self.safe.update(t_ns, self.p_slip if ticked else None)
        return Prediction(t_ns, self.p_slip, self.safe.mode, tuple(events))

    def _advance(self, t_ns: int, x: np.ndarray) -> int:
        """Add the ticks in (previous stamp, t_ns]; returns how many."""
        clock = self.spec.clock_ns
        if self._last is None:
            self._next_tick = t_ns
        t0, x0 = self._last or (t_ns, x)
        self._last = (t_ns, x)
        if t_ns < self._next_tick:  # most samples: no tick yet
            if self._cue:
                self._cue.push(t_ns, x)
            return 0
        ticks = range(self._next_tick, t_ns + 1, clock)
        self._next_tick = ticks[-1] + clock
        gap = t_ns - t0 > self.max_gap_ns
        if len(ticks) >= self._len:  # a long gap: the whole history goes
            self._buf[:] = np.nan
            self._intact = 0
            if self._dep:
                self._dep.reset()
            ticks = ticks[-self._len :]
        pushed = False
        for tk in ticks:
            exact = tk == t_ns
            if exact and self._cue:  # a sample on a tick is that tick's (t - clock, t]
                self._cue.push(t_ns, x)
                pushed = True
            row = (
                x
                if exact
                else (
                    np.full(36, np.nan)
                    if gap or t_ns == t0
                    else x0 + (x - x0) * ((tk - t0) / (t_ns - t0))
                )
            )
            self._shift(row)
        if self._cue and not pushed:
            self._cue.push(t_ns, x)
        return len(ticks)

    def _shift(self, row: np.ndarray) -> None:
        w = self._w = (self._w + 1) % self._len
        self._intact = self._intact + 1 if np.isfinite(row).all() else 0
        new = self._buf[w]
        new[:36] = row
        if self._dep:
            new[36:40] = self._dep.step(row)
        if self._cue:
            new[self._cue_at :] = self._cue.take()
        self._buf[w + self._len] = new

    def _take_row(self) -> bool:
        """The newest tick's feature row into ``self._row32``; False while not ready."""
        # training used only ticks whose whole history was valid, whatever lags it kept
        if self._intact < self.spec.history:
            return False
        start = (self._w + 1) * self.n
        np.take(self._flat[start : start + self._len * self.n], self._idx, out=self._row32)
        return bool(np.isfinite(self._row32).all())

    def _bind(self, session):
        """Bind the model's input and outputs to numpy buffers once: a call then copies and
        allocates nothing. Models exported before the forest took float32 rows (a double
        input with the scaler in the graph) get a float64 copy of the row."""
        # here, not at the top: keeps onnxruntime out of the robot-side predictor
        from onnxruntime import OrtValue

        outs = session.get_outputs()
        double = session.get_inputs()[0].type == "tensor(double)"
        self._in = np.empty((1, len(self._idx)), np.float64 if double else np.float32)
        # float32, as in training; for a float32 input, take writes straight into it
        self._row32 = np.empty(len(self._idx), np.float32) if double else self._in[0]
        self._label = np.zeros((1,), np.int64)
        self._probs = np.zeros((1, 2), np.float32)
        io = session.io_binding()
        io.bind_ortvalue_input(self.input, OrtValue.ortvalue_from_numpy(self._in))
        io.bind_ortvalue_output(outs[0].name, OrtValue.ortvalue_from_numpy(self._label))
        io.bind_ortvalue_output(outs[1].name, OrtValue.ortvalue_from_numpy(self._probs))
        return io

    def _predict(self) -> float | None:
        if not self._take_row():
            return None
        if self._in.dtype == np.float64:
            self._in[0] = self._row32
        self.session.run_with_iobinding(self._io)
        p = float(self._probs[0, 1])
        return p if self._cal is None else self._cal.one(p)

    def features(self) -> np.ndarray:
        """The feature row of the newest tick, (F,) float32 (all NaN while not ready)."""
        ready = self._take_row()
        return self._row32.copy() if ready else np.full(len(self._idx), np.nan, np.float32)
