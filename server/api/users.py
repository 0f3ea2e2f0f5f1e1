"""Users: the caller, and (admin) the accounts."""

from __future__ import annotations

from fastapi import APIRouter, status

from server.api.deps import AdminDep, DbDep, UserDep
from server.audit import audit
from server.schemas import Me, UserCreate, UserRead
from server.services import users
from server.storage import models

router = APIRouter(prefix="/api/users", tags=["users"])


@router.get("/me", response_model=Me)
def me(user: UserDep) -> Me:
    return Me(username=user.username, role=user.role)  # type: ignore[arg-type]


@router.post("", response_model=UserRead, status_code=status.HTTP_201_CREATED)
def add_user(body: UserCreate, admin: AdminDep, db: DbDep) -> models.User:
    user = users.create_user(db, body.username, body.password, body.role)
    audit(db, admin.username, "create", f"user:{user.id}", f"{body.username} as {body.role}")
    return user


@router.get("", response_model=list[UserRead])
def list_users(admin: AdminDep, db: DbDep) -> list[models.User]:
    audit(db, admin.username, "read", "users")
    return users.list_users(db)
