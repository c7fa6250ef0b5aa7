"""Property-based: every operation of the app's own OpenAPI, fuzzed, on both backends.

Schemathesis generates requests from ``/openapi.json`` (valid ones and, through Hypothesis,
edge cases: huge integers, odd strings, missing fields) and sends them with a user token and
with a worker token. No response may be a 5xx, and every documented response must match its
schema. The example count is bounded (``FUZZ_EXAMPLES``, ``derandomize``) so ``make test``
stays within its budget and a failure reproduces.
"""

from __future__ import annotations

import os
from typing import Any

import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import response_schema_conformance

FUZZ_EXAMPLES = int(os.environ.get("SIMKNOT_FUZZ_EXAMPLES", "10"))
"""Examples per operation and token (raise it for a longer hunt: ``SIMKNOT_FUZZ_EXAMPLES``)."""


def _fuzz(api: Any, headers: dict[str, str]) -> None:
    """Every operation, ``FUZZ_EXAMPLES`` generated requests each; lists every failing one."""
    schema = schemathesis.openapi.from_asgi("/openapi.json", api.app)
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) > 40, "the schema lost operations"
    failures: list[str] = []
    for operation in operations:

        @given(case=operation.as_strategy())
        @fuzz_settings
        def check(case: Any) -> None:
            case.call_and_validate(
                headers=headers, checks=[not_a_server_error, response_schema_conformance]
            )

        try:
            check()
        except Exception as exc:
            failures.append(f"{operation.method.upper()} {operation.path}: {exc}"[:2000])
    assert not failures, "\n\n".join(failures)


fuzz_settings = settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=list(HealthCheck),
    database=None,
)


def test_user_token_never_gets_a_5xx(api: Any) -> None:
    _fuzz(api, api.user)


def test_worker_token_never_gets_a_5xx(api: Any) -> None:
    _fuzz(api, api.worker)
