"""Typed records: what a stage hands across its boundary, and the API answers with.

A record is a :class:`~typing.TypedDict`: at run time a plain dict (so the stages keep
reading ``job["status"]``), to mypy a checked shape, and to pydantic (FastAPI's response
models, the OpenAPI schema) a strict object. Each stage owns its records:
``prepare.jobs.Job``, ``prepare.review.LabelEvent``, ``prepare.models.ModelVersion`` and so
on. An entity the stages use with attributes and methods (``prepare.ingest.Run``,
``prepare.detect.Detection``) is instead a frozen pydantic model with ``extra="forbid"``:
the same one declaration serves the stage and the API.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any

from pydantic import BeforeValidator, ConfigDict, Field, with_config


def json_integer(v: Any) -> Any:
    """JSON Schema's integer, no more: an int or a float with no fraction (JSON's 5.0 is the
    integer 5); never a bool (Python's True is an int) nor a string (pydantic's lax mode
    takes "5")."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError("must be an integer")
    if isinstance(v, float):
        if not v.is_integer():
            raise ValueError("must be an integer")
        return int(v)
    return v


def json_number(v: Any) -> Any:
    """JSON Schema's number, no more: an int or a float, never a bool (Python's True is an
    int: ``{"contamination": false}`` was stored as 0.0) nor a string."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError("must be a number")
    return v


JsonFloat = Annotated[float, BeforeValidator(json_number)]
"""A number in a request body, exactly as its JSON Schema ("type": "number") says."""

JsonInt = Annotated[int, BeforeValidator(json_integer)]
"""An integer in a request body, exactly as its JSON Schema ("type": "integer") says. With
bounds in a list's items (where a ``Field`` cannot go), put them before the validator, or the
schema shows them raw: ``Annotated[int, Interval(ge=0), BeforeValidator(json_integer)]``."""


Ns = Annotated[int, Field(description="Nanoseconds on the log's clock")]
"""A time: integer nanoseconds (ranges are half-open)."""

Stamp = Annotated[str, Field(description="UTC time, ISO 8601")]


def record(*examples: dict[str, Any]) -> Callable[[type], type]:
    """Declare a TypedDict a record: keys it does not name are refused when it is validated
    (so a route that answers with more than it declares fails its tests instead of
    documenting less than it sends), with ``examples`` for the OpenAPI."""
    extra: dict[str, Any] = {"examples": list(examples)} if examples else {}
    return with_config(ConfigDict(extra="forbid", json_schema_extra=extra))


__all__ = ["JsonFloat", "JsonInt", "Ns", "Stamp", "json_integer", "json_number", "record"]
