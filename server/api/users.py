"""Users: the caller, and (admin) the accounts."""

from __future__ import annotations

from fastapi import APIRouter, Request, status

from server.api.deps import AdminDep, DatabaseDep, DbDep, LimiterDep, SettingsDep, UserDep
from server.audit import audit
from server.schemas import Me, PasswordChange, Token, UserCreate, UserRead
from server.services import users
from server.storage import models

router = APIRouter(prefix="/api/users", tags=["users"])


@router.get("/me", response_model=Me)
def me(user: UserDep) -> Me:
    return Me(username=user.username, role=user.role)  # type: ignore[arg-type]


@router.post("/me/password", response_model=Token)
def change_password(body: PasswordChange, user: UserDep, request: Request, db: DbDep,
                    database: DatabaseDep, settings: SettingsDep, limiter: LimiterDep) -> Token:
    """Change one's own password. Every token of the user made before ends at once, this
    request's too: the answer carries the caller's new token. 403 when `current_password`
    is wrong (counted like a failed login: 429 after too many), 422 for a new password
    shorter than 8 characters or equal to the current one."""
    client = request.client.host if request.client else "?"
    return Token(access_token=users.change_password(db, database, settings, limiter, user,
                                                    body.current_password, body.new_password,
                                                    client))


@router.post("", response_model=UserRead, status_code=status.HTTP_201_CREATED)
def add_user(body: UserCreate, admin: AdminDep, db: DbDep) -> models.User:
    user = users.create_user(db, body.username, body.password, body.role)
    audit(db, admin.username, "create", f"user:{user.id}", f"{body.username} as {body.role}")
    return user


@router.get("", response_model=list[UserRead])
def list_users(admin: AdminDep, db: DbDep) -> list[models.User]:
    audit(db, admin.username, "read", "users")
    return users.list_users(db)
