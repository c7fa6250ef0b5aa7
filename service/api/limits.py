"""Request limits applied before any handler runs.

Bodies over their size limit are a 413 problem; a NUL character in the path or the query
string is a 422 problem (PostgreSQL cannot hold NUL in text, so a lookup by such a name or key
would otherwise be a database error).
"""

from __future__ import annotations

import json
import re

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.api.problems import PROBLEM_JSON
from service.errors import PayloadTooLarge

ARTIFACT_UPLOAD = re.compile(r"^/api/v1/worker/artifacts/\d+/content$")


class BodyLimitMiddleware:
    """Rejects bodies over ``max_body`` bytes (``max_upload`` for artifact uploads).

    A declared ``Content-Length`` over the limit is refused before reading; a chunked body is
    counted as it arrives and refused when it crosses the limit.
    """

    def __init__(self, app: ASGIApp, max_body: int, max_upload: int) -> None:
        self.app = app
        self.max_body = max_body
        self.max_upload = max_upload

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Check the declared length, then count the bytes."""
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        if "\x00" in scope["path"] or b"%00" in scope["query_string"].lower().replace(
            b"%2500", b""
        ):
            await _problem(
                send, scope["path"], 422, "Unprocessable Content",
                "the path or query string contains a NUL character (%00), which is not allowed",
            )  # fmt: skip
            return
        limit = self.max_upload if ARTIFACT_UPLOAD.match(scope["path"]) else self.max_body
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > limit:
            await _refuse(send, scope["path"], int(declared), limit)
            return
        if declared is None and limit == self.max_body:
            await self._buffered(scope, receive, send, limit)
            return
        received = 0

        async def counting_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:  # streaming uploads read the body in their handler
                    raise PayloadTooLarge(f"request body over the {limit}-byte limit")
            return message

        await self.app(scope, counting_receive, send)

    async def _buffered(self, scope: Scope, receive: Receive, send: Send, limit: int) -> None:
        """Read a body of unknown length (chunked) first, so one too big gets a clean 413."""
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                await _refuse(send, scope["path"], size, limit, declared=False)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        sent = False

        async def replay() -> Message:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


async def _refuse(send: Send, path: str, size: int, limit: int, declared: bool = True) -> None:
    detail = (
        f"request body of {size} bytes is over the {limit}-byte limit"
        if declared
        else f"request body is over the {limit}-byte limit"
    )
    await _problem(send, path, 413, "Content Too Large", detail)


async def _problem(send: Send, path: str, status: int, title: str, detail: str) -> None:
    """Answer with a problem document and close the connection (the body was not read)."""
    body = json.dumps(
        {
            "type": "about:blank",
            "title": title,
            "status": status,
            "detail": detail,
            "instance": path,
        }
    ).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", PROBLEM_JSON.encode()),
                (b"content-length", str(len(body)).encode()),
                (b"connection", b"close"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})
