"""The routes' dependencies as Annotated aliases: the app's parts (the only reads of
app.state), the database session, the caller and an admin caller."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Annotated, Any

from fastapi import Depends
from fastapi.security import OAuth2PasswordBearer
from sqlalchemy.orm import Session
from starlette.requests import HTTPConnection

from server.live.manager import Manager
from server.security import LoginLimiter
from server.services.access import require_admin, user_from_token
from server.settings import Settings
from server.storage import models
from server.storage.db import Database
from server.viewer.bridge import ViewerBridge

bearer = OAuth2PasswordBearer(tokenUrl="/api/auth/token", auto_error=False)


def _app_part(name: str) -> Callable[[HTTPConnection], Any]:
    """The dependency returning the app's `name`, set by the lifespan (server/app.py)."""
    async def part(conn: HTTPConnection) -> Any:  # async: no worker thread for a lookup
        return getattr(conn.app.state, name)
    part.__name__ = f"get_{name}"
    return part


SettingsDep = Annotated[Settings, Depends(_app_part("settings"))]
ManagerDep = Annotated[Manager, Depends(_app_part("manager"))]
#: the Database itself, for routes that open their own transactions (in a worker thread)
DatabaseDep = Annotated[Database, Depends(_app_part("db"))]
LimiterDep = Annotated[LoginLimiter, Depends(_app_part("login_limiter"))]
ViewerDep = Annotated[ViewerBridge, Depends(_app_part("viewer"))]


def get_db(database: DatabaseDep) -> Iterator[Session]:
    with database.session() as s:
        yield s


#: scope="function": the session commits when the route returns, before the response is sent
DbDep = Annotated[Session, Depends(get_db, scope="function")]
TokenDep = Annotated[str | None, Depends(bearer)]


def get_user(db: DbDep, settings: SettingsDep, token: TokenDep) -> models.User:
    return user_from_token(db, settings, token)


UserDep = Annotated[models.User, Depends(get_user)]


def get_admin(user: UserDep) -> models.User:
    return require_admin(user)


AdminDep = Annotated[models.User, Depends(get_admin)]
