"""Logs and runs replayed through the online predictor: CSV/MCAP outputs, deployment replay,
and the slip-risk map."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from prepare.calibration import threshold_rule
from prepare.csvcells import safe
from prepare.errors import BadRequest
from prepare.predict.online import SAFE_HOLD_NS, ModeChange, SafeMode, SlipPredictor

RISK_TOPIC = "/prepare/p_slip"


def replay_samples(pred: SlipPredictor, t_ns: np.ndarray, values: np.ndarray) -> dict[str, Any]:
    """Push every sample; per sample p_slip (NaN: not ready) and mode, and the mode changes."""
    p = np.full(len(t_ns), np.nan)
    modes = np.empty(len(t_ns), dtype=object)
    events: list[ModeChange] = []
    for k, (t, x) in enumerate(zip(t_ns, values)):
        out = pred.push(int(t), x)
        p[k] = np.nan if out.p_slip is None else out.p_slip
        modes[k] = out.mode
        events.extend(out.events)
    return {"p": p, "mode": modes, "events": events}


def _ordered(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(t, kind="stable")
    t, x = t[order], x[order]
    keep = np.concatenate(([True], np.diff(t) != 0))
    return t[keep], x[keep]


def predict_logs(
    model_dir: Path,
    logs: list[Path],
    out_dir: Path,
    *,
    safe_gait: str = "crawl",
    hold_s: float = SAFE_HOLD_NS / 1e9,
    threshold: float | None = None,
    labels: Path | None = None,
) -> list[dict[str, Any]]:
    """``OUT_DIR/<stem>.csv`` (stamp_ns, p_slip, mode per input sample) and ``<stem>.mcap``.
    ``threshold`` overrides the card's; with ``labels`` (the labels export's CSV) each log's
    report gets the event metrics against the confirmed slips within its time span."""
    # here, not at the top: keeps sqlite-utils out of the robot-side predictor
    from prepare.ingest import read_log

    slips = read_slips(labels) if labels is not None else None
    out_dir.mkdir(parents=True, exist_ok=True)
    first = SlipPredictor.load(model_dir)  # the model is read once, for every log
    tau = first.safe.threshold if threshold is None else threshold
    report = []
    for log in logs:
        data = read_log(Path(log))
        t, x = _ordered(np.asarray(data.stamps_ns, np.int64), np.asarray(data.values, float))
        safe = SafeMode(threshold=tau, safe_gait=safe_gait, hold_ns=int(hold_s * 1e9))
        res = replay_samples(SlipPredictor(first.session, first.card, safe_mode=safe), t, x)
        stem = Path(log).stem
        _write_csv(out_dir / f"{stem}.csv", t, res)
        _write_mcap(out_dir / f"{stem}.mcap", t, res)
        report.append(
            {
                "log": str(log),
                "samples": len(t),
                "csv": str(out_dir / f"{stem}.csv"),
                "ready": int(np.isfinite(res["p"]).sum()),
                "threshold": tau,
                "threshold_rule": threshold_rule(first.card, threshold),
                "safe_mode_changes": len(res["events"]),
            }
            | (
                {}
                if slips is None
                else {
                    "events": sample_events(
                        t, res["p"], slips, tau, first.card.get("lookahead_ms", 0)
                    )
                }
            )
        )
    return report


def read_slips(path: Path) -> list[tuple[int, int]]:
    """The confirmed slips of a labels CSV (``prepare labels export``): [onset, offset) ns."""
    with Path(path).open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if rows and not {"start_ns", "end_ns", "verdict"} <= set(rows[0]):
        raise BadRequest(
            f"{path}: a labels CSV needs start_ns, end_ns and verdict columns "
            "(as `prepare labels export` writes)"
        )
    out = []
    for n, r in enumerate(rows, start=2):
        if r["verdict"] != "slip":
            continue
        try:
            out.append(
                (int(r.get("onset_ns") or r["start_ns"]), int(r.get("offset_ns") or r["end_ns"]))
            )
        except ValueError:
            raise BadRequest(f"{path}: row {n} has a time that is not an integer") from None
    return sorted(out)


def sample_events(
    t: np.ndarray, p: np.ndarray, slips: list[tuple[int, int]], threshold: float, lookahead_ms: int
) -> dict[str, Any]:
    """Event metrics of a replay on its own samples (they stand in for ticks: the metrics
    need a timeline, not the tick clock), against the slips within the log's span."""
    # here, not at the top: keeps scikit-learn out of the robot-side predictor
    from prepare.train import event_metrics

    y = np.zeros(len(t), np.int8)
    for a, b in slips:
        lo, hi = np.searchsorted(t, [a, b])
        y[lo:hi] = 1
    period = int(np.median(np.diff(t))) if len(t) > 1 else 1
    ready = np.isfinite(p)
    m = event_metrics(
        np.ones(int(ready.sum())),
        np.flatnonzero(ready),
        y[ready],
        p[ready],
        threshold=threshold,
        lookahead=int(round(lookahead_ms * 1e6 / period)),
        clock_ns=period,
    )
    return m | {"labelled_slips": sum(1 for a, b in slips if a < t[-1] and b > t[0])}


def _write_csv(path: Path, t, res) -> None:
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["stamp_ns", "p_slip", "mode"])
        for stamp, p, mode in zip(t, res["p"], res["mode"]):
            w.writerow([int(stamp), "" if np.isnan(p) else f"{p:.6f}", safe(mode)])
    tmp.replace(path)


def _write_mcap(path: Path, t, res) -> None:
    # here, not at the top: keeps mcap out of the robot-side predictor
    from mcap.writer import Writer

    tmp = path.with_suffix(".mcap.tmp")
    schema = {
        "type": "object",
        "title": "prepare.SlipPrediction",
        "properties": {"p_slip": {"type": ["number", "null"]}, "mode": {"type": "string"}},
    }
    with tmp.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="prepare-annotator")
        sid = w.register_schema("prepare.SlipPrediction", "jsonschema", json.dumps(schema).encode())
        cid = w.register_channel(RISK_TOPIC, "json", sid)
        for stamp, p, mode in zip(t, res["p"], res["mode"]):
            msg = {"p_slip": None if np.isnan(p) else round(float(p), 6), "mode": mode}
            w.add_message(
                cid, log_time=int(stamp), publish_time=int(stamp), data=json.dumps(msg).encode()
            )
        w.finish()
    tmp.replace(path)


def safe_intervals(t: np.ndarray, modes: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) stamp ranges where the mode was not normal."""
    safe = np.asarray([m != "normal" for m in modes])
    padded = np.concatenate([[False], safe, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    ends = list(t[1:]) + [t[-1] + 1] if len(t) else []
    return [(int(t[a]), int(ends[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


def warning_report(t, res, slips: list[tuple[int, int]], threshold: float) -> dict[str, Any]:
    """Slips preceded by safe mode, the safe-mode time share, and each warning's lead time:
    from the last rise of p_slip above the threshold to the slip's onset."""
    spans = safe_intervals(t, res["mode"])
    high = np.nan_to_num(res["p"], nan=0.0) > threshold
    rises = np.flatnonzero(high & ~np.concatenate([[False], high[:-1]]))
    entered = [int(t[k]) for k in rises]
    leads, covered, caught = [], 0, 0
    for onset, offset in slips:
        if any(a <= onset < b for a, b in spans):
            covered += 1
            before = [e for e in entered if e <= onset]
            leads.append((onset - before[-1]) / 1e6 if before else None)
        if any(a < offset and b > onset for a, b in spans):
            caught += 1
    duration = float(t[-1] - t[0]) if len(t) > 1 else 1.0
    return {
        "slips": len(slips),
        "slips_preceded_by_safe_mode": covered,
        "slips_in_safe_mode_by_their_end": caught,
        "safe_time_share": sum(b - a for a, b in spans) / duration,
        "lead_ms": leads,
        "safe_intervals": spans,
    }
