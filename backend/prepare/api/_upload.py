"""Stream a multipart upload straight to a file under the data folder, with a size cap.

The file part is written as it arrives (never held in memory); other form
fields are small text kept in a dict. Exceeding the cap stops the transfer
and removes the partial file.
"""

from __future__ import annotations

import uuid
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

from fastapi import Request
from python_multipart.multipart import MultipartParser, parse_options_header

from prepare.errors import BadUpload, FileTooLarge, PrepareError

if TYPE_CHECKING:  # a typing-only name of python-multipart
    from python_multipart.multipart import MultipartCallbacks

MAX_FIELD_BYTES = 64 * 1024  # a site name or a joint map; each other form field at most
MAX_FIELDS = 16  # form fields besides the file


class _Receiver:
    def __init__(self, folder: Path, cap: int) -> None:
        self.folder, self.cap = folder, cap
        self.fields: dict[str, str] = {}
        self.file_path: Path | None = None
        self.file_name: str | None = None
        self.file_bytes = 0
        self._headers: dict[str, str] = {}
        self._field, self._value = b"", b""
        self._name: str | None = None
        self._buffer = bytearray()
        self._out: BinaryIO | None = None

    def callbacks(self) -> MultipartCallbacks:
        return {
            "on_header_field": self._on_hfield,
            "on_header_value": self._on_hvalue,
            "on_header_end": self._on_hend,
            "on_headers_finished": self._on_headers,
            "on_part_data": self._on_data,
            "on_part_end": self._on_end,
            "on_part_begin": self._on_begin,
        }

    def _on_begin(self) -> None:
        self._headers, self._buffer = {}, bytearray()

    def _on_hfield(self, data: bytes, start: int, end: int) -> None:
        self._field += data[start:end]

    def _on_hvalue(self, data: bytes, start: int, end: int) -> None:
        self._value += data[start:end]

    def _on_hend(self) -> None:
        self._headers[self._field.decode("latin-1").lower()] = self._value.decode("latin-1")
        self._field, self._value = b"", b""

    def _on_headers(self) -> None:
        _, params = parse_options_header(self._headers.get("content-disposition", ""))
        self._name = params.get(b"name", b"").decode("utf-8", "replace")
        filename = params.get(b"filename")
        if len(self.fields) >= MAX_FIELDS:
            raise BadUpload(f"over {MAX_FIELDS} form fields besides the file")
        if filename is not None and self._name == "file":
            if self.file_path is not None:
                raise BadUpload("send one file per upload")
            self.file_name = Path(filename.decode("utf-8", "replace")).name or "upload"
            self.folder.mkdir(parents=True, exist_ok=True)
            self.file_path = self.folder / f"{uuid.uuid4().hex}.part"
            self._out = self.file_path.open("wb")

    def _on_data(self, data: bytes, start: int, end: int) -> None:
        if self._out is not None:
            self.file_bytes += end - start
            if self.file_bytes > self.cap:
                raise FileTooLarge(
                    f"the upload is over the limit of {self.cap} bytes (PREPARE_MAX_UPLOAD_BYTES)",
                    limit=self.cap,
                )
            self._out.write(data[start:end])
        else:
            self._buffer += data[start:end]
            if len(self._buffer) > MAX_FIELD_BYTES:
                raise BadUpload(f"form field {self._name!r} is over {MAX_FIELD_BYTES} bytes")

    def _on_end(self) -> None:
        if self._out is not None:
            self._out.close()
            self._out = None
        elif self._name:
            self.fields[self._name] = self._buffer.decode("utf-8", "replace")

    @property
    def path(self) -> Path:
        """Where the uploaded file was written."""
        if self.file_path is None:
            raise BadUpload("the form has no 'file' field with a file in it")
        return self.file_path

    def discard(self) -> None:
        if self._out is not None:
            self._out.close()
        if self.file_path is not None:
            self.file_path.unlink(missing_ok=True)


async def receive_upload(request: Request, folder: Path, cap: int) -> _Receiver:
    """Parse ``request`` as multipart/form-data with a ``file`` part; see :class:`_Receiver`."""
    ctype, params = parse_options_header(request.headers.get("content-type", ""))
    if ctype != b"multipart/form-data" or b"boundary" not in params:
        raise BadUpload(
            "send the log as multipart/form-data with a 'file' field "
            f"(got Content-Type {ctype.decode('latin-1') or 'none'!r})"
        )
    length = request.headers.get("content-length")
    if length and length.isdigit() and int(length) > cap + MAX_FIELD_BYTES:
        raise FileTooLarge(
            f"the upload is {length} bytes; the limit is {cap} bytes (PREPARE_MAX_UPLOAD_BYTES)",
            limit=cap,
        )
    receiver = _Receiver(folder, cap)
    parser = MultipartParser(params[b"boundary"], receiver.callbacks())
    try:
        async for chunk in request.stream():
            parser.write(chunk)
        parser.finalize()
    except PrepareError:
        receiver.discard()
        raise
    except Exception as exc:  # the multipart parser's own errors
        receiver.discard()
        raise BadUpload(f"the multipart body cannot be parsed: {exc}") from None
    if receiver.file_path is None:
        raise BadUpload("the form has no 'file' field with a file in it")
    return receiver


async def body_at_most(request: Request, cap: int, what: str) -> bytes:
    """The request body, read as it streams in and refused (413) the moment it passes
    ``cap`` bytes, or before reading when its Content-Length says it will."""
    length = request.headers.get("content-length", "")
    if length.isdigit() and int(length) > cap:
        raise FileTooLarge(f"{what} is {length} bytes; the limit is {cap}", limit=cap)
    parts, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > cap:
            raise FileTooLarge(f"{what} is over the limit of {cap} bytes", limit=cap)
        parts.append(chunk)
    return b"".join(parts)
