"""Read the joint-state and odometry channels of an MCAP file.

With a summary section, channels are found from it and only the chunks that
hold wanted channels are read (no full scan). Without one (or when it is
damaged) the file is streamed; a truncated stream keeps every intact record
before the damage and says how much was lost.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from pathlib import Path
from typing import BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel as McapChannel
from mcap.records import Chunk, Message, Schema
from mcap.stream_reader import StreamReader

from prepare.errors import CorruptLog
from prepare.ingest._bounded import DEFAULT_RATIO, Budget, decompress
from prepare.ingest._sources import Channel, Contents

_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05


MAX_MESSAGES = 20_000_000  # joint-state messages read from one log


class _State:
    def __init__(self, budget: Budget) -> None:
        self.budget = budget
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.wanted: set[int] = set()

    def add_schema(self, schema: Schema) -> None:
        self.schemas[schema.id] = schema

    def add_channel(self, ch: McapChannel) -> None:
        if ch.id in self.channels:
            return
        schema = self.schemas.get(ch.schema_id)
        info = Channel(
            topic=ch.topic,
            type=schema.name if schema else "",
            encoding=ch.message_encoding,
            schema_encoding=schema.encoding if schema else "",
            schema=schema.data if schema else b"",
        )
        self.channels[ch.id] = info
        if info.role:
            self.wanted.add(ch.id)

    def add_message(self, channel_id: int, log_time: int, data: bytes) -> None:
        ch = self.channels[channel_id]
        ch.datas.append(data)
        ch.log_times.append(log_time)
        if len(ch.datas) % 65536 == 0:
            self.check_count()

    def check_count(self) -> None:
        n = sum(len(self.channels[c].datas) for c in self.wanted)
        if n > MAX_MESSAGES:
            raise CorruptLog(
                f"over {MAX_MESSAGES} joint-state messages (about 110 hours at "
                "50 Hz): refused; split the log",
                messages=n,
            )


def read_mcap(path: Path, *, inflate_ratio: float = DEFAULT_RATIO) -> Contents:
    state = _State(Budget(path.stat().st_size, inflate_ratio))
    warnings: list[str] = []
    with path.open("rb") as f:
        summary = _summary(f)
        if summary is not None and summary.channels and summary.chunk_indexes:
            _read_indexed(f, summary, state)
        else:
            f.seek(0)
            lost = _read_stream(f, state, os.fstat(f.fileno()).st_size)
            if lost:
                warnings.append(lost)
    state.check_count()
    return Contents("mcap", list(state.channels.values()), warnings)


def _summary(f: BinaryIO):
    try:
        return SeekingReader(f).get_summary()
    except (
        McapError,
        struct.error,
        ValueError,
        EOFError,
        OSError,
        KeyError,
        MemoryError,
        OverflowError,
    ):
        return None  # a damaged or missing summary: stream the file instead


def _read_indexed(f: BinaryIO, summary, state: _State) -> None:
    for schema in summary.schemas.values():
        state.add_schema(schema)
    for channel in summary.channels.values():
        state.add_channel(channel)
    if not state.wanted:
        return
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        offsets = index.message_index_offsets
        if offsets and not state.wanted.intersection(offsets):
            continue  # the message index says this chunk holds none of our channels
        f.seek(index.chunk_start_offset + 1 + 8)
        try:
            chunk = Chunk.read(ReadDataStream(f))
        except (McapError, struct.error, EOFError, ValueError, MemoryError, OverflowError) as exc:
            # MemoryError: a damaged length field asks the reader for an absurd buffer
            raise CorruptLog(
                f"chunk at byte {index.chunk_start_offset} cannot be read: {exc}",
                offset=index.chunk_start_offset,
            ) from None
        _chunk_records(chunk, state, index.chunk_start_offset)


def _read_stream(f: BinaryIO, state: _State, size: int) -> str | None:
    reader = StreamReader(f, emit_chunks=True, validate_crcs=False)
    good_end, records = 0, 0
    try:
        for record in reader.records:
            if isinstance(record, Schema):
                state.add_schema(record)
            elif isinstance(record, McapChannel):
                state.add_channel(record)
            elif isinstance(record, Message):
                if record.channel_id in state.wanted:
                    state.add_message(record.channel_id, record.log_time, record.data)
            elif isinstance(record, Chunk):
                _chunk_records(record, state, good_end)
            good_end, records = f.tell(), records + 1
    except CorruptLog:
        raise
    except (
        McapError,
        struct.error,
        EOFError,
        ValueError,
        UnicodeDecodeError,
        MemoryError,
        OverflowError,
    ) as exc:
        if records == 0:
            raise CorruptLog(f"not a readable MCAP file: {exc}") from None
        if not any(state.channels[c].datas for c in state.wanted):
            raise CorruptLog(
                f"the MCAP file is damaged at byte {good_end} of {size} "
                f"({type(exc).__name__}: {exc}) before any joint-state message",
                offset=good_end,
                size=size,
            ) from None
        return (
            f"the file is truncated or damaged at byte {good_end} of {size}: kept every "
            f"intact record before it, lost the last {size - good_end} bytes"
        )
    return None


def _decompress(chunk: Chunk, budget: Budget, offset: int) -> bytes:
    data = decompress(
        chunk.compression,
        chunk.data,
        budget,
        stated=chunk.uncompressed_size,
        what=f"the chunk at byte {offset}",
    )
    if len(data) != chunk.uncompressed_size:
        raise CorruptLog(
            f"the chunk at byte {offset} decompressed to {len(data)} bytes, its "
            f"header says {chunk.uncompressed_size}",
            offset=offset,
        )
    return data


def _chunk_records(chunk: Chunk, state: _State, offset: int) -> None:
    data = _decompress(chunk, state.budget, offset)
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CorruptLog(
            f"bad CRC in the chunk at byte {offset}: the file is corrupt", offset=offset
        )
    pos, end_all = 0, len(data)
    unpack = struct.unpack_from
    wanted = state.wanted
    while pos < end_all:
        if pos + 9 > end_all:
            raise CorruptLog(f"a record in the chunk at byte {offset} is cut short")
        op, length = unpack("<BQ", data, pos)
        pos += 9
        end = pos + length
        if end > end_all:
            raise CorruptLog(f"a record in the chunk at byte {offset} runs past the chunk")
        if op == _OP_MESSAGE:
            (cid,) = unpack("<H", data, pos)
            if cid in wanted:
                (log_time,) = unpack("<Q", data, pos + 6)
                ch = state.channels[cid]
                ch.datas.append(data[pos + 22 : end])
                ch.log_times.append(log_time)
        elif op == _OP_SCHEMA:
            state.add_schema(Schema.read(ReadDataStream(io.BytesIO(data[pos:end]))))
        elif op == _OP_CHANNEL:
            state.add_channel(McapChannel.read(ReadDataStream(io.BytesIO(data[pos:end]))))
        pos = end
    state.check_count()
