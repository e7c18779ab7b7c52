"""The exception hierarchy. Every error the app raises on purpose is one of these.

::

    PrepareError                  (code, message, http_status, detail)
    ├── ConfigError               a PREPARE_* setting is invalid
    ├── BadRequest                a value out of range or unknown (also a ValueError)
    │   ├── UnknownDetector       a detector name not in prepare.detect.DETECTORS
    │   ├── BadUpload             a multipart upload without its file, or malformed
    │   └── PredictorError        predictor input of the wrong shape or order
    ├── BadLabel                  a label that contradicts itself or its item (422)
    ├── NotFound                  a run, job or file that does not exist
    ├── Conflict                  the request clashes with the current state
    ├── Unauthorized              no valid session or token (log in)
    ├── Forbidden                 logged in, but the role does not allow it
    ├── Unavailable               a part the request needs is not answering (503)
    │   └── DatabaseDamaged       annotations.db fails its check: restore a backup
    ├── TooManyRequests           over a per-user or global cap (429)
    │   └── TooManyAttempts       failed log-ins: wait (detail retry_after)
    └── IngestError               a log file cannot become a run
        ├── UnsupportedFormat     not MCAP, ROS 1 bag, ROS 2 .db3 or CSV
        ├── FileTooLarge          over PREPARE_MAX_UPLOAD_BYTES
        ├── CorruptLog            truncated beyond recovery, bad CRC, bad record
        │   └── DecompressionBomb a compressed part inflates past its claim or the caps
        ├── NoJointStates         no joint-state channel (lists what was found)
        ├── UndecodableEncoding   a joint-state channel in an encoding we cannot read
        ├── UnmappableJoints      joint names that map to no canonical joint
        ├── UnknownRobot          a robot not known, or names that fit none or several
        └── BadSamples            stamps or values that cannot be repaired

Each class registers itself in :data:`ERROR_TYPES` by its ``code`` (``__init_subclass__``),
so a stored error comes back as its own class. The API turns each into one JSON shape,
``{"error": {"code", "message", "detail"}}`` with ``http_status``; the CLI prints
``error: <message>`` and exits 1.
"""

from __future__ import annotations

from typing import Any

ERROR_TYPES: dict[str, type[PrepareError]] = {}
"""Every error class by its ``code``; each subclass registers itself as it is defined."""

MAX_ITEMS = 50  # of a stored list or mapping; the rest counted
MAX_CHARS = 2000  # of a stored text


def bounded(value: Any, *, items: int = MAX_ITEMS, chars: int = MAX_CHARS) -> Any:
    """``value`` cut to a bounded size for storing or showing, saying what was left out: a
    text past ``chars``, a list or mapping past ``items`` (a CSV header of 2 million names
    once made a job's stored error 22.9 MB, and every poll of the jobs list carried it)."""
    if isinstance(value, str):
        if len(value) <= chars:
            return value
        return value[: max(chars - 40, 0)] + f" ... ({len(value)} characters, cut)"
    if isinstance(value, list | tuple):
        kept = [bounded(v, items=items, chars=chars) for v in value[:items]]
        return kept + ([f"... and {len(value) - items} more"] if len(value) > items else [])
    if isinstance(value, dict):
        out = {
            bounded(str(k), chars=200): bounded(v, items=items, chars=chars)
            for k, v in list(value.items())[:items]
        }
        if len(value) > items:
            out["..."] = f"and {len(value) - items} more"
        return out
    return value


class PrepareError(Exception):
    """The base of every error the project raises: a code, an HTTP status and details.

    A subclass must set a ``code`` of its own, unused by any other: the API's error shape and
    :func:`error_from_dict` (a failed job's stored error) tell the classes apart by it."""

    code = "error"
    http_status = 400

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "code" not in cls.__dict__:
            raise TypeError(f"{cls.__name__} must set a code of its own")
        if cls.code in ERROR_TYPES:
            raise TypeError(f"{cls.__name__}: code {cls.code!r} is {ERROR_TYPES[cls.code]}'s")
        ERROR_TYPES[cls.code] = cls

    def __init__(self, message: str, **detail: Any) -> None:
        message = bounded(message)  # it may quote what it refuses, and that can be huge
        super().__init__(message)
        self.message = message
        self.detail = bounded(detail)

    def to_dict(self) -> dict[str, Any]:
        return {"code": self.code, "message": self.message, "detail": self.detail}


class Unauthorized(PrepareError):
    code = "unauthorized"
    http_status = 401


class Forbidden(PrepareError):
    code = "forbidden"
    http_status = 403


class Unavailable(PrepareError):
    code = "unavailable"
    http_status = 503


class DatabaseDamaged(Unavailable):
    code = "database_damaged"


class TooManyRequests(PrepareError):
    code = "too_many_requests"
    http_status = 429


class TooManyAttempts(TooManyRequests):
    code = "too_many_attempts"


class ConfigError(PrepareError):
    code = "config_error"
    http_status = 500


class BadRequest(PrepareError, ValueError):
    """A value the caller gave is out of range or unknown: the message names it and what was
    expected. Also a ValueError, which is what it is to a library caller."""

    code = "bad_request"
    http_status = 400


class UnknownDetector(BadRequest):
    """A detector name that is not one of prepare.detect.DETECTORS."""

    code = "unknown_detector"


class BadUpload(BadRequest):
    """A multipart upload without its file, with too many or too long fields, or unparsable."""

    code = "bad_upload"


class PredictorError(BadRequest):
    """Input the online predictor cannot use: wrong shape or joint order, stamps going back."""

    code = "predictor_error"


class BadLabel(PrepareError):
    """A label that contradicts itself or its item (422)."""

    code = "bad_label"
    http_status = 422


class NotFound(PrepareError):
    code = "not_found"
    http_status = 404


class Conflict(PrepareError):
    code = "conflict"
    http_status = 409


class IngestError(PrepareError):
    code = "ingest_error"
    http_status = 422


class UnsupportedFormat(IngestError):
    code = "unsupported_format"
    http_status = 415


class FileTooLarge(IngestError):
    code = "file_too_large"
    http_status = 413


class CorruptLog(IngestError):
    code = "corrupt_log"


class DecompressionBomb(CorruptLog):
    code = "decompression_bomb"


class NoJointStates(IngestError):
    code = "no_joint_states"


class UndecodableEncoding(IngestError):
    code = "undecodable_encoding"


class UnmappableJoints(IngestError):
    code = "unmappable_joints"


class UnknownRobot(IngestError):
    code = "unknown_robot"


class BadSamples(IngestError):
    code = "bad_samples"


ERROR_TYPES[PrepareError.code] = PrepareError


def error_from_dict(data: dict[str, Any]) -> PrepareError:
    """Rebuild an error stored as :meth:`PrepareError.to_dict` (e.g. by a failed job)."""
    cls = ERROR_TYPES.get(data.get("code", ""), PrepareError)
    return cls(data.get("message", "unknown error"), **(data.get("detail") or {}))
