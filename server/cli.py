"""The `maghand` command: the estimator's offline commands, plus `serve` and `users`."""

from __future__ import annotations

import argparse
import os
import secrets
import sys
from collections.abc import Sequence
from typing import Any

from estimator.cli import EXIT_BAD_INPUT, build_parser, exit_with
from estimator.cli import main as estimator_main


def add_server_commands(sub: Any) -> None:
    serve = sub.add_parser("serve", help="run the MagHand server",
                           description="Run the web server (simulated glove always available).")
    serve.add_argument("--host", default=None, help="address to listen on (default 127.0.0.1)")
    serve.add_argument("--port", type=int, default=None, help="port (default 8000)")
    serve.add_argument("--device", default=None, help="sim, replay:FILE or ble:NAME")
    serve.set_defaults(run=run_serve)
    users = sub.add_parser("users", help="manage users")
    kinds = users.add_subparsers(dest="action", required=True, metavar="ACTION")
    admin = kinds.add_parser("create-admin", help="create an admin account")
    admin.add_argument("username")
    admin.add_argument("--password", help="default: MAGHAND_ADMIN_PASSWORD, else generated")
    admin.set_defaults(run=run_create_admin)


def _settings(args: argparse.Namespace) -> Any:
    from server.settings import Settings
    overrides = {k: v for k, v in (("host", getattr(args, "host", None)),
                                   ("port", getattr(args, "port", None)),
                                   ("device", getattr(args, "device", None))) if v is not None}
    return Settings(**overrides)


def run_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from server.app import create_app
    settings = _settings(args)
    generated = None
    if not settings.admin_user and not _has_users(settings):
        generated = secrets.token_urlsafe(12)
        settings = settings.model_copy(update={"admin_user": "admin", "admin_password": generated})
    if settings.device.startswith("replay:") and not os.path.exists(settings.device[7:]):
        print(f"maghand: error: --device: no recording file '{settings.device[7:]}'",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    url = f"http://{settings.host}:{settings.port}"
    print(f"MagHand server on {url} (database {settings.url}; devices: simulated glove"
          f"{'' if settings.device == 'sim' else ', ' + settings.device})", flush=True)
    if generated:
        print(f"First start: log in as 'admin' with password {generated} (change it; set "
              "MAGHAND_ADMIN_USER / MAGHAND_ADMIN_PASSWORD to choose)", flush=True)
    elif settings.admin_user:
        print(f"Log in as '{settings.admin_user}' (MAGHAND_ADMIN_PASSWORD)", flush=True)
    print(f"API documentation: {url}/docs", flush=True)
    # pose messages are ~300 bytes: per-viewer compression would cost more CPU than it saves
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="info",
                ws_per_message_deflate=False)
    return 0


def _has_users(settings: Any) -> bool:
    from sqlalchemy import func, inspect, select

    from server.storage import models
    from server.storage.db import Database
    if settings.url.startswith("sqlite") and not (settings.data_dir / "maghand.sqlite3").exists() \
            and not settings.database_url:
        return False
    db = Database(settings.url)
    try:
        if not inspect(db.engine).has_table("users"):
            return False
        with db.session() as s:
            return bool(s.scalar(select(func.count()).select_from(models.User)))
    finally:
        db.close()


def run_create_admin(args: argparse.Namespace) -> int:
    from server.errors import DomainError
    from server.services.users import create_user
    from server.storage.db import Database, migrate
    settings = _settings(args)
    password = args.password or settings.admin_password or secrets.token_urlsafe(12)
    if len(password) < 8:
        print("maghand: error: --password: at least 8 characters", file=sys.stderr)
        return EXIT_BAD_INPUT
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    db = Database(settings.url)
    try:
        migrate(db.engine)
        try:
            with db.session() as s:
                create_user(s, args.username, password, "admin")
        except DomainError as exc:
            print(f"maghand: error: {exc.message}", file=sys.stderr)
            return EXIT_BAD_INPUT
    finally:
        db.close()
    print(f"admin '{args.username}' created" + ("" if args.password or settings.admin_password
                                                 else f"; password {password}"))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    add_server_commands(sub)
    return estimator_main(argv, parser)


def entry() -> None:
    """The installed `maghand` command."""
    exit_with(main())


if __name__ == "__main__":
    entry()
