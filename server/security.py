"""Passwords (argon2), signed access tokens (JWT, HS256), share tokens, login rate limit."""

from __future__ import annotations

import hashlib
import secrets
import threading
import time
from collections import defaultdict, deque
from datetime import UTC, datetime, timedelta
from typing import Any

import jwt
from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

ROLES = ("admin", "clinician", "viewer")
_hasher = PasswordHasher()


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def verify_password(password_hash: str, password: str) -> bool:
    try:
        return _hasher.verify(password_hash, password)
    except (VerificationError, InvalidHashError):
        return False


def credential_stamp(password_hash: str) -> str:
    """A short digest of the user's password hash, carried in each access token: a new
    password makes a new hash, so every token made before it stops matching (on every server
    process, with nothing stored per token)."""
    return hashlib.sha256(password_hash.encode()).hexdigest()[:16]


def access_token(user_id: str, key: str, minutes: int, stamp: str) -> str:
    """A signed token for the user; `stamp`: credential_stamp of the password hash now."""
    payload = {"sub": user_id, "typ": "access", "pwd": stamp,
               "exp": datetime.now(UTC) + timedelta(minutes=minutes)}
    return jwt.encode(payload, key, algorithm="HS256")


def user_of_token(token: str, key: str) -> tuple[str, str] | None:
    """The user id and credential stamp of a valid, unexpired access token, else None."""
    try:
        payload: dict[str, Any] = jwt.decode(token, key, algorithms=["HS256"])
    except jwt.PyJWTError:
        return None
    sub, stamp = payload.get("sub"), payload.get("pwd")
    if payload.get("typ") != "access" or not isinstance(sub, str) or not isinstance(stamp, str):
        return None
    return sub, stamp


SHARE_PREFIX = "shr_"


def new_share_token() -> str:
    """256 random bits; the prefix tells a share token from an access token at a glance."""
    return SHARE_PREFIX + secrets.token_urlsafe(32)


def token_digest(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


class LoginLimiter:
    """At most `attempts` failed logins per (user name, client) within `window_s`."""

    def __init__(self, attempts: int, window_s: float) -> None:
        self.attempts, self.window_s = attempts, window_s
        self._failures: dict[tuple[str, str], deque[float]] = defaultdict(deque)
        self._lock = threading.Lock()

    def _recent(self, key: tuple[str, str]) -> deque[float]:
        times = self._failures[key]
        cutoff = time.monotonic() - self.window_s
        while times and times[0] < cutoff:
            times.popleft()
        return times

    def retry_after(self, username: str, client: str) -> float:
        """Seconds until another attempt is allowed; 0 when it is allowed now."""
        with self._lock:
            times = self._recent((username.lower(), client))
            if len(times) < self.attempts:
                return 0.0
            return max(0.0, times[0] + self.window_s - time.monotonic())

    def failed(self, username: str, client: str) -> None:
        with self._lock:
            self._recent((username.lower(), client)).append(time.monotonic())

    def succeeded(self, username: str, client: str) -> None:
        with self._lock:
            self._failures.pop((username.lower(), client), None)
