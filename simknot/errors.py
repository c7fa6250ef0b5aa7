"""The client's errors: one type for what the service refused, one for a sequence that failed."""

from __future__ import annotations

from typing import Any


class ApiError(Exception):
    """The service answered with an error (``application/problem+json``).

    Attributes:
        status: The HTTP status (0 when the service could not be reached at all).
        detail: The server's ``detail``, which is also the exception's message.
        title: The problem's ``title`` (``"Not Found"``...).
        problem: The whole problem document (``type``, ``title``, ``status``, ``detail``...).
    """

    def __init__(self, status: int, detail: str, problem: dict[str, Any] | None = None) -> None:
        super().__init__(detail)
        self.status = status
        self.detail = detail
        self.problem = problem or {}
        self.title = str(self.problem.get("title", ""))

    def __str__(self) -> str:
        return f"{self.status}: {self.detail}" if self.status else self.detail


class SequenceFailedError(RuntimeError):
    """A sequence :meth:`~simknot.Client.wait` waited for ended ``failed`` or ``cancelled``.

    Attributes:
        sequence: The sequence as the service returned it last (``status``, ``error``, steps).
    """

    def __init__(self, sequence: dict[str, Any]) -> None:
        failed = [s for s in sequence.get("steps", []) if s.get("error")]
        why = sequence.get("error") or (failed[0]["error"] if failed else None)
        message = f"sequence {sequence.get('id')} {sequence.get('status')}"
        super().__init__(f"{message}: {why}" if why else message)
        self.sequence = sequence
