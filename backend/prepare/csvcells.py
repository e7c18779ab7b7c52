"""Text cells of the CSV files the app writes, neutralised against formula injection.

A spreadsheet runs a cell that starts with ``=``, ``+``, ``-`` or ``@`` (and, in some, a tab
or a carriage return) as a formula: an annotator's comment ``=HYPERLINK(...)`` in an export
would run on a lead's machine. OWASP's rule: such a text cell gets a leading ``'``, which
spreadsheets show as text. :func:`restore` takes the quote off again on import, so an
export imports back to the same labels. Numbers are written as numbers (a negative one is
not text and is left alone).
"""

from __future__ import annotations

from typing import Any

TRIGGERS = ("=", "+", "-", "@", "\t", "\r")


def safe(value: Any) -> Any:
    """``value`` as a CSV cell: text that a spreadsheet would run as a formula, quoted."""
    if isinstance(value, str) and value.startswith(TRIGGERS):
        return "'" + value
    return value


def restore(text: str | None) -> str | None:
    """A cell read back: the quote :func:`safe` added, taken off."""
    if text and text.startswith("'") and text[1:].startswith(TRIGGERS):
        return text[1:]
    return text
