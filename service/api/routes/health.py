"""``/livez``, ``/readyz`` and ``/metrics`` (no token needed; ``GET`` or ``HEAD``).

``HEAD`` answers like ``GET`` without the body (load balancers and probes use it); it is left
out of the OpenAPI document, which would otherwise list every operation twice.
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest
from sqlalchemy import text

from service.api.problems import problem_response

router = APIRouter(tags=["health"])


@router.get("/livez")
async def livez() -> dict[str, str]:
    """The process is up."""
    return {"status": "ok"}


@router.get("/readyz", responses={503: {"description": "database or broker unreachable"}})
def readyz(request: Request) -> JSONResponse:
    """The database and the broker answer (503 problem+json naming which does not)."""
    state = request.app.state
    failures = {}
    try:
        with state.sessions.read() as session:
            session.execute(text("SELECT 1"))
    except Exception as exc:  # any driver error means not ready
        failures["database"] = f"{type(exc).__name__}: {exc}"
    try:
        state.dispatcher.ping()
    except Exception as exc:  # any transport error means not ready
        failures["broker"] = f"{type(exc).__name__}: {exc}"
    if failures:
        detail = "; ".join(f"{name} unreachable ({why})" for name, why in failures.items())
        return problem_response(503, "Service Unavailable", detail, "/readyz")
    return JSONResponse({"status": "ready", "database": "ok", "broker": "ok"})


@router.get("/metrics", response_class=Response)
def metrics(request: Request) -> Response:
    """Prometheus text: requests and latencies by route, jobs by status, queue depth."""
    return Response(
        generate_latest(request.app.state.metrics.registry), media_type=CONTENT_TYPE_LATEST
    )


router.add_api_route("/livez", livez, methods=["HEAD"], include_in_schema=False)
router.add_api_route("/readyz", readyz, methods=["HEAD"], include_in_schema=False)
router.add_api_route("/metrics", metrics, methods=["HEAD"], include_in_schema=False)
