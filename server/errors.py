"""Domain errors: what went wrong in terms of the domain, each with the message a caller sees.

The services, the live layer and the CLI raise and catch these; the API maps each class to
its HTTP status in one exception handler (server/api/errors.py, `STATUS`)."""

from __future__ import annotations


class DomainError(Exception):
    """A refused operation; `message` says why (and often what to do)."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class NotFound(DomainError):
    """No such thing, or the caller may not see it."""


class Forbidden(DomainError):
    """The caller may see it but not do this."""


class Conflict(DomainError):
    """The thing's present state does not allow it (running, taken, not ready yet)."""


class Invalid(DomainError):
    """A value in the request is unusable; the message names the field first."""


class Malformed(DomainError):
    """The request itself is unusable (a protocol it lacks), not a value in it."""


class Unavailable(DomainError):
    """A device or radio this needs cannot be reached now."""


class Unauthorized(DomainError):
    """No valid credentials (a missing, bad or expired token or share link)."""


class TooManyAttempts(DomainError):
    """Too many failed logins; retry after `retry_after_s` seconds."""

    def __init__(self, message: str, retry_after_s: int) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s
