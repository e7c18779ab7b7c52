"""The roles and the API token scopes, declared once (the accounts, the API's access rules
and the CLI read them from here; no import beyond the standard library, so that the CLI's
argument parser can)."""

from __future__ import annotations

from typing import Literal, get_args

Role = Literal["annotator", "lead", "admin"]  # least first
Scope = Literal["read", "annotate", "full"]
ROLES: tuple[str, ...] = get_args(Role)
SCOPES: tuple[str, ...] = get_args(Scope)
RANK = {"anonymous": 0} | {role: k + 1 for k, role in enumerate(ROLES)}
