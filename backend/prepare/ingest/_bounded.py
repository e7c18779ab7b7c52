"""The one decompression path of every container, streamed and bounded twice.

A compressed chunk may say anything about its size, and a codec's own frame header may too
(zstd's content size, bz2's extra streams). So no codec is asked for "all of it": each is
read piece by piece, and stops one byte past the smaller of two caps:

* per chunk, :data:`MAX_CHUNK_BYTES` (writers use a few MiB);
* per file, ``ratio`` times the file's own size, summed over its chunks: joint states
  compress about 10x, so the default 50x refuses a bomb of any size while it is still small
  (a cap tied to the upload limit would let a 2 GB bomb through).
"""

from __future__ import annotations

import bz2
import dataclasses

from prepare.errors import CorruptLog, DecompressionBomb

MAX_CHUNK_BYTES = 256 * 1024 * 1024
DEFAULT_RATIO = 50.0
PIECE = 1 << 20  # read this much output at a time


@dataclasses.dataclass
class Budget:
    """How many decompressed bytes one file may still produce."""

    file_size: int
    ratio: float = DEFAULT_RATIO
    used: int = 0

    @property
    def total(self) -> int:
        return int(self.ratio * max(self.file_size, 1))

    def chunk_cap(self) -> int:
        return min(MAX_CHUNK_BYTES, self.total - self.used)

    def take(self, n: int, what: str) -> None:
        self.used += n
        if self.used > self.total:
            raise DecompressionBomb(
                f"{what} inflates the {self.file_size}-byte file past {self.ratio:g}x its size "
                f"({self.total} bytes, PREPARE_MAX_INFLATE_RATIO): refused as a decompression "
                "bomb",
                limit=self.total,
                file_size=self.file_size,
            )


def decompress(
    codec: str, data: bytes, budget: Budget, *, stated: int | None = None, what: str = "a chunk"
) -> bytes:
    """``data`` decompressed with ``codec`` (zstd, lz4, bz2 or "" for none), refused as a
    :class:`DecompressionBomb` past ``stated`` bytes (the container's own claim) or the caps."""
    cap = budget.chunk_cap()
    if stated is not None and stated > MAX_CHUNK_BYTES:
        raise DecompressionBomb(
            f"{what} claims {stated} bytes uncompressed; the limit is "
            f"{MAX_CHUNK_BYTES}: refused as a decompression bomb",
            stated=stated,
        )
    if stated is not None and stated > cap:
        budget.take(stated, what)  # a claim past the file's cap: refused before any work
    limit = min(cap, stated) if stated is not None else cap
    if codec == "":
        out = data
    elif codec in _CODECS:
        try:
            out = _CODECS[codec](data, limit + 1)
        except DecompressionBomb:
            raise
        except Exception as exc:  # each codec raises its own error types
            raise CorruptLog(f"{what} ({codec}) does not decompress: {exc}") from None
    else:
        raise CorruptLog(
            f"{what}: compression {codec!r} is not supported; expected zstd, lz4, bz2 or none",
            compression=codec,
        )
    if stated is not None and len(out) > stated:
        raise DecompressionBomb(
            f"{what} inflates past the {stated} bytes its header states: "
            "refused as a decompression bomb",
            stated=stated,
        )
    if len(out) > cap:
        if cap < MAX_CHUNK_BYTES:
            budget.take(len(out), what)  # the file's cap was the nearer: it raises
        raise DecompressionBomb(
            f"{what} inflates past {MAX_CHUNK_BYTES} bytes: refused as a decompression bomb",
            limit=MAX_CHUNK_BYTES,
        )
    budget.take(len(out), what)
    return out


def _zstd(data: bytes, most: int) -> bytes:
    # here, not at the top: keeps zstandard out of start-up
    import zstandard

    # stream_reader ignores the frame's stated content size: it yields what it decodes
    with zstandard.ZstdDecompressor().stream_reader(data) as r:
        out, size = [], 0
        while size < most and (piece := r.read(min(PIECE, most - size))):
            out.append(piece)
            size += len(piece)
    return b"".join(out)


def _lz4(data: bytes, most: int) -> bytes:
    # here, not at the top: keeps lz4 out of start-up
    import lz4.frame

    d = lz4.frame.LZ4FrameDecompressor()
    out = _stream(d, data, most)
    if not d.eof and len(out) < most:
        raise CorruptLog("an lz4 frame ends early")
    return out


def _bz2(data: bytes, most: int) -> bytes:
    # bz2.decompress reads every concatenated stream; so does this, one at a time, bounded
    out, size, rest = [], 0, data
    while rest and size < most:
        d = bz2.BZ2Decompressor()
        piece = _stream(d, rest, most - size)
        out.append(piece)
        size += len(piece)
        if not d.eof and size < most:
            raise CorruptLog("a bz2 stream ends early")
        rest = d.unused_data if d.eof else b""
    return b"".join(out)


def _stream(d, data: bytes, most: int) -> bytes:
    """One stream of a bz2/lz4 decompressor object, at most ``most`` bytes of it."""
    out, size = [], 0
    piece = d.decompress(data, max_length=min(PIECE, most))
    while True:
        out.append(piece)
        size += len(piece)
        if d.eof or size >= most or not piece:
            return b"".join(out)
        piece = d.decompress(b"", max_length=min(PIECE, most - size))


_CODECS = {"zstd": _zstd, "lz4": _lz4, "bz2": _bz2}
