"""Domain errors raised by the store and the handlers.

``service.api.problems`` maps each to HTTP in one place (RFC 9457 problem+json).
"""

from __future__ import annotations

from typing import Any


class ServiceError(Exception):
    """Base of every error a client can cause; ``status`` is its HTTP status."""

    status = 400
    title = "Bad Request"

    def __init__(self, detail: str, **extra: Any) -> None:
        super().__init__(detail)
        self.detail = detail
        self.extra = extra


class Unauthorized(ServiceError):
    """No bearer token, or one the service does not know."""

    status = 401
    title = "Unauthorized"


class Forbidden(ServiceError):
    """A known token whose role may not do this (a worker deleting, a user posting results)."""

    status = 403
    title = "Forbidden"


class NotFound(ServiceError):
    """The resource does not exist."""

    status = 404
    title = "Not Found"

    def __init__(self, resource: str, resource_id: object) -> None:
        super().__init__(f"{resource} {resource_id} does not exist", resource=resource)


class NotAcceptable(ServiceError):
    """None of the media types in ``Accept`` can be produced."""

    status = 406
    title = "Not Acceptable"


class Conflict(ServiceError):
    """The request clashes with the resource's state (e.g. results for a finished job)."""

    status = 409
    title = "Conflict"


class PayloadTooLarge(ServiceError):
    """The request body is over the documented limit."""

    status = 413
    title = "Content Too Large"


class InvalidInput(ServiceError):
    """A request field is well-formed JSON but not acceptable; ``field`` names it."""

    status = 422
    title = "Unprocessable Content"

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}", errors=[{"field": field, "message": message}])
        self.field = field
        self.message = message
