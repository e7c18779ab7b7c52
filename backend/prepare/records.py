"""Typed records: what a stage hands across its boundary, and the API answers with.

A record is a :class:`~typing.TypedDict`: at run time a plain dict (so the stages keep
reading ``job["status"]``), to mypy a checked shape, and to pydantic (FastAPI's response
models, the OpenAPI schema) a strict object. Each stage owns its records:
``prepare.ingest.RunRecord``, ``prepare.jobs.Job``, ``prepare.review.LabelEvent``,
``prepare.models.ModelVersion`` and so on.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any

from pydantic import ConfigDict, Field, with_config

Ns = Annotated[int, Field(description="Nanoseconds on the log's clock")]
"""A time: integer nanoseconds (ranges are half-open)."""

Stamp = Annotated[str, Field(description="UTC time, ISO 8601")]


def record(*examples: dict[str, Any]) -> Callable[[type], type]:
    """Declare a TypedDict a record: keys it does not name are refused when it is validated
    (so a route that answers with more than it declares fails its tests instead of
    documenting less than it sends), with ``examples`` for the OpenAPI."""
    extra: dict[str, Any] = {"examples": list(examples)} if examples else {}
    return with_config(ConfigDict(extra="forbid", json_schema_extra=extra))


__all__ = ["Ns", "Stamp", "record"]
