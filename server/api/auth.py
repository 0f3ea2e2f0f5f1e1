"""POST /api/auth/token: the OAuth2 password flow, rate-limited per user name and client."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request
from fastapi.security import OAuth2PasswordRequestForm

from server.api.deps import DatabaseDep, DbDep, LimiterDep, SettingsDep
from server.schemas import Token
from server.services.users import log_in

router = APIRouter(tags=["auth"])


@router.post("/api/auth/token", response_model=Token)
def login(form: Annotated[OAuth2PasswordRequestForm, Depends()], request: Request, db: DbDep,
          database: DatabaseDep, settings: SettingsDep, limiter: LimiterDep) -> Token:
    client = request.client.host if request.client else "?"
    return Token(access_token=log_in(db, database, settings, limiter, form.username,
                                     form.password, client))
