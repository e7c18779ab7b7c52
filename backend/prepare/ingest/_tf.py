"""The base pose from a TF chain: ``tf2_msgs/TFMessage`` on ``/tf``, composed up to the root.

The body frame is the first of :data:`BODY_FRAMES` the log has; its pose is the product of
the transforms from the tree's root (``odom``, ``vision``, ...) down to it, each interpolated
at the body transform's stamps.
"""

from __future__ import annotations

import struct

import numpy as np

from prepare.errors import CorruptLog
from prepare.ingest._decode import _Cursor

BODY_FRAMES = ("body", "base_link", "base")


def parse_tf(buf: bytes, encoding: str) -> list[tuple[int, str, str, np.ndarray]]:
    """(stamp_ns, parent, child, [x y z qw qx qy qz]) for each transform of one message."""
    cdr = encoding == "cdr"
    if encoding not in ("cdr", "ros1"):
        return []
    try:
        cur = _Cursor(buf, 4 if cdr else 0, "<" if not cdr or buf[1] == 1 else ">")
        cur.pos = cur.base
        out = []
        for _ in range(cur.u32()):
            if cdr:
                cur.align(4)
                sec, nsec = struct.unpack_from(cur.e + "iI", buf, cur.pos)
                cur.pos += 8
            else:
                _seq, sec, nsec = struct.unpack_from("<III", buf, cur.pos)
                cur.pos += 12
            parent, child = cur.string(cdr), cur.string(cdr)
            if cdr:
                cur.align(8)
            x, y, z, qx, qy, qz, qw = struct.unpack_from(cur.e + "7d", buf, cur.pos)
            cur.pos += 56
            out.append(
                (
                    sec * 1_000_000_000 + nsec,
                    parent.lstrip("/"),
                    child.lstrip("/"),
                    np.array([x, y, z, qw, qx, qy, qz]),
                )
            )
    except (struct.error, ValueError, IndexError) as exc:
        raise CorruptLog(f"a TFMessage cannot be decoded as {encoding}: {exc}") from None
    return out


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        -1,
    )


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    qv = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], -1)
    conj = q * np.array([1, -1, -1, -1])
    return _qmul(_qmul(q, qv), conj)[..., 1:]


def _at(series: tuple[np.ndarray, np.ndarray], t: np.ndarray) -> np.ndarray:
    stamps, poses = series
    out = np.column_stack([np.interp(t, stamps, poses[:, c]) for c in range(7)])
    out[:, 3:] /= np.linalg.norm(out[:, 3:], axis=1, keepdims=True).clip(1e-12)
    return out


def base_pose_from_tf(messages: list[tuple[bytes, str]]) -> tuple[np.ndarray, np.ndarray, str]:
    """Stamps (N,), poses (N, 7) of the body in the root frame, and the chain used ('' if none)."""
    edges: dict[str, tuple[str, list[int], list[np.ndarray]]] = {}
    for data, encoding in messages:
        for stamp, parent, child, pose in parse_tf(data, encoding):
            entry = edges.setdefault(child, (parent, [], []))
            if entry[0] == parent:
                entry[1].append(stamp)
                entry[2].append(pose)
    body = next((b for b in BODY_FRAMES if b in edges), None)
    if body is None:
        return np.zeros(0, np.int64), np.zeros((0, 7)), ""
    series = {c: (np.array(s, np.int64), np.array(p)) for c, (_, s, p) in edges.items()}
    for c, (stamps, poses) in series.items():
        order = np.argsort(stamps, kind="stable")
        series[c] = (stamps[order], poses[order])
    t = series[body][0]
    pose = series[body][1].copy()
    chain, frame = [body], edges[body][0]
    while frame in edges and frame not in chain:  # compose parent transforms up to the root
        up = _at(series[frame], t)
        pose[:, :3] = up[:, :3] + _rotate(up[:, 3:], pose[:, :3])
        pose[:, 3:] = _qmul(up[:, 3:], pose[:, 3:])
        chain.append(frame)
        frame = edges[frame][0]
    chain.append(frame)
    return t, pose, " -> ".join(reversed(chain))
