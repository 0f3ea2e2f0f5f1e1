"""User accounts and logging in."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.audit import audit
from server.errors import Conflict, Forbidden, Invalid, TooManyAttempts, Unauthorized
from server.security import (
    LoginLimiter,
    access_token,
    credential_stamp,
    hash_password,
    verify_password,
)
from server.settings import Settings
from server.storage import models
from server.storage.db import Database


def create_user(db: Session, username: str, password: str, role: str) -> models.User:
    """A new account; Conflict when the name is taken."""
    if db.scalars(select(models.User).where(models.User.username == username)).first():
        raise Conflict(f"user name '{username}' is taken")
    user = models.User(username=username, password_hash=hash_password(password), role=role)
    db.add(user)
    db.flush()
    return user


def list_users(db: Session) -> list[models.User]:
    return list(db.scalars(select(models.User).order_by(models.User.username)))


def log_in(db: Session, database: Database, settings: Settings, limiter: LoginLimiter,
           username: str, password: str, client: str) -> str:
    """An access token for the user; TooManyAttempts while the name and client are locked
    out, Unauthorized for a wrong name or password (audited in its own transaction, which
    the refusal does not roll back)."""
    wait = limiter.retry_after(username, client)
    if wait > 0:
        raise TooManyAttempts(f"too many failed logins; try again in {wait:.0f} s",
                              int(wait) + 1)
    user = db.scalars(select(models.User).where(models.User.username == username)).first()
    if user is None or not verify_password(user.password_hash, password):
        limiter.failed(username, client)
        with database.session() as own:
            audit(own, username[:100], "login_failed", f"client:{client}")
        raise Unauthorized("wrong user name or password")
    limiter.succeeded(username, client)
    audit(db, user.username, "login", f"user:{user.id}")
    return token_for(user, settings)


def token_for(user: models.User, settings: Settings) -> str:
    """A new access token for the user, stamped with the user's password as it is now."""
    return access_token(user.id, settings.signing_key, settings.token_minutes,
                        credential_stamp(user.password_hash))


def change_password(db: Session, database: Database, settings: Settings, limiter: LoginLimiter,
                    user: models.User, current: str, new: str, client: str) -> str:
    """Sets the user's own password after checking the current one; every token of the user
    made before ends (their stamp no longer matches), so the caller gets a new token. A
    wrong current password counts as a failed login (the same limit: a stolen token cannot
    guess the password), Forbidden; TooManyAttempts while locked out; Invalid when the new
    password is the current one."""
    wait = limiter.retry_after(user.username, client)
    if wait > 0:
        raise TooManyAttempts(f"too many wrong passwords; try again in {wait:.0f} s",
                              int(wait) + 1)
    if not verify_password(user.password_hash, current):
        limiter.failed(user.username, client)
        with database.session() as own:  # the refusal's rollback keeps this record
            audit(own, user.username, "password_change_failed", f"user:{user.id}")
        raise Forbidden("the current password is wrong")
    if new == current:
        raise Invalid("new_password: it is the current password; choose another")
    limiter.succeeded(user.username, client)
    user.password_hash = hash_password(new)
    audit(db, user.username, "password_change", f"user:{user.id}")
    db.flush()
    return token_for(user, settings)
