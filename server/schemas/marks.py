"""Event marks of a session and the list of a session's share links."""

from __future__ import annotations

import math
from datetime import datetime

from pydantic import BaseModel, Field, field_validator


class MarkCreate(BaseModel):
    """`t`: seconds on the session's device clock (the stream's `t`); omitted on a running
    session, the latest frame's time is used."""

    label: str = Field(min_length=1, max_length=200)
    t: float | None = Field(default=None, ge=0)

    @field_validator("label")
    @classmethod
    def _not_blank(cls, value: str) -> str:
        value = value.strip()
        if not value:
            raise ValueError("the label is empty")
        return value

    @field_validator("t")
    @classmethod
    def _finite(cls, value: float | None) -> float | None:
        if value is not None and not math.isfinite(value):
            raise ValueError("t must be a finite number of seconds")
        return value


class MarkBrief(BaseModel):
    """A mark as GET /api/sessions/{id} lists it (to a share viewer too): when and what,
    not who made it, as the stream's `{"event": "mark"}` message."""

    t: float
    label: str


class MarkRead(BaseModel):
    id: str
    t: float
    label: str
    created_at: datetime
    created_by: str  # the user's name


class ShareListed(BaseModel):
    """A share link as listed for its session: the token itself is never shown again."""

    id: str
    created_at: datetime
    expires_at: datetime
    revoked_at: datetime | None
    active: bool
