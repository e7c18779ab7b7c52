"""The admin commands: backup, restore, users."""

from __future__ import annotations

import argparse
from pathlib import Path

from prepare.roles import ROLES, SCOPES
from prepare.settings import Settings


def add_commands(sub, commands: dict) -> None:
    """Add this module's sub-commands to ``sub`` and their functions to ``commands``."""
    b = sub.add_parser(
        "backup",
        help="copy annotations.db with SQLite's online backup API (safe while the app runs)",
    )
    b.add_argument("-o", "--out", type=Path, required=True, help="the backup file to write")
    r = sub.add_parser(
        "restore",
        help="replace annotations.db with a backup (refused while the app or its worker "
        "has it open; the current database is kept beside it)",
    )
    r.add_argument("file", type=Path)
    u = sub.add_parser("users", help="create and list users, make API tokens")
    usub = u.add_subparsers(dest="users_command", required=True, metavar="ACTION")
    uc = usub.add_parser("create", help="a user with a one-time password (printed once)")
    uc.add_argument("username")
    uc.add_argument("--role", choices=ROLES, default="annotator")
    usub.add_parser("list", help="users and their roles")
    ut = usub.add_parser(
        "token",
        help="a new API token for a user (printed once), for the "
        "HTTP API: Authorization: Bearer TOKEN",
    )
    ut.add_argument("username")
    ut.add_argument("--name", default="cli", help="what the token is for")
    ut.add_argument(
        "--scope",
        choices=SCOPES,
        default="full",
        help="read: GET and websockets; annotate: also labels, the queue and "
        "replays; full: all the user's role allows (default)",
    )
    ut.add_argument(
        "--expires-days",
        type=float,
        default=None,
        help="days until the token stops working (default: never)",
    )
    commands.update({"backup": backup, "restore": restore, "users": users})


def backup(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import backup as run_backup

    out = run_backup(settings, args.out)
    print(
        f"wrote {out['path']} ({out['bytes']} bytes, integrity {out['integrity']}); run "
        f"arrays and model files stay in {settings.data_dir}: copy that folder as well"
    )
    return 0


def restore(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import restore as run_restore

    out = run_restore(settings, args.file)
    print(
        f"restored {out['path']} from {args.file} (schema {out['migrations']}, integrity "
        f"{out['integrity']})"
    )
    return 0


def users(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare import auth
    from prepare.db import connect

    db = connect(settings, migrate=True)
    cmd = args.users_command
    if cmd == "create":
        user, once = auth.create_user(db, args.username, args.role)
        auth.audit(db, "cli", "user created", user["username"], role=user["role"])
        print(
            f"created {user['role']} {user['username']}; one-time password (change it at "
            f"first login): {once}"
        )
    elif cmd == "list":
        for u in auth.list_users(db):
            print(
                f"{u['id']:4d} {u['username']:20s} {u['role']:9s}"
                + (" disabled" if u["disabled"] else "")
                + (" (one-time password)" if u["must_change"] else "")
            )
    else:
        user = auth.get_user(db, args.username)
        _, token = auth.new_token(
            db, user["id"], args.name, scope=args.scope, expires_days=args.expires_days
        )
        auth.audit(
            db,
            "cli",
            "token created",
            user["username"],
            name=args.name,
            scope=args.scope,
            expires_days=args.expires_days,
        )
        print(token)
    return 0
