"""The worker-facing body that carries a service resource (the rest: ``contract.worker``)."""

from __future__ import annotations

from contract.common import Output
from service.schemas.jobs import JobOut


class JobStarted(Output):
    """The claimed job (its ``spec`` says what to do) and which delivery this is."""

    job: JobOut
    attempt: int
