"""Prometheus metrics of one app: requests by route, latencies, jobs by status, queue depth.

Each app has its own registry (no global state), served at ``GET /metrics``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

from prometheus_client import CollectorRegistry, Counter, Histogram
from prometheus_client.core import GaugeMetricFamily
from prometheus_client.registry import Collector
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.jobs.kinds import JOB_STATUSES

LATENCY_BUCKETS = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0)


class JobsCollector(Collector):
    """Reads job counts from the database at scrape time (the durable truth)."""

    def __init__(
        self,
        counts_by_status: Callable[[], dict[str, int]],
        queue_depths: Callable[[], dict[str, int]],
    ) -> None:
        self._counts = counts_by_status
        self._depths = queue_depths

    def describe(self) -> Iterator[GaugeMetricFamily]:
        """The families this collector yields (so registering it reads no database)."""
        yield GaugeMetricFamily("simknot_jobs", "Jobs by status.", labels=["status"])
        yield GaugeMetricFamily(
            "simknot_queue_depth", "Queued jobs waiting for a worker, by queue.", labels=["queue"]
        )

    def collect(self) -> Iterator[GaugeMetricFamily]:
        """Yield ``simknot_jobs{status}`` and ``simknot_queue_depth{queue}``."""
        jobs = GaugeMetricFamily("simknot_jobs", "Jobs by status.", labels=["status"])
        counts = self._counts()
        for status in JOB_STATUSES:
            jobs.add_metric([status], counts.get(status, 0))
        yield jobs
        depth = GaugeMetricFamily(
            "simknot_queue_depth", "Queued jobs waiting for a worker, by queue.", labels=["queue"]
        )
        for queue, count in sorted(self._depths().items()):
            depth.add_metric([queue], count)
        yield depth


class Metrics:
    """The registry and request metrics of one app."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry(auto_describe=True)
        self.requests = Counter(
            "simknot_http_requests",
            "HTTP requests by method, route template and status.",
            ["method", "route", "status"],
            registry=self.registry,
        )
        self.latency = Histogram(
            "simknot_http_request_duration_seconds",
            "HTTP request latency by method and route template.",
            ["method", "route"],
            buckets=LATENCY_BUCKETS,
            registry=self.registry,
        )

    def add_jobs_collector(self, collector: JobsCollector) -> None:
        """Register the database-backed job gauges."""
        self.registry.register(collector)


class MetricsMiddleware:
    """Counts and times every HTTP request by its route template (``/api/v1/jobs/{job_id}``)."""

    def __init__(self, app: ASGIApp, metrics: Metrics) -> None:
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Time the request and label it once it has been routed."""
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = 500

        async def send_wrapper(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            route: Any = scope.get("route")
            template = getattr(route, "path", None) or "unmatched"
            method = scope["method"]
            self.metrics.requests.labels(method, template, str(status)).inc()
            self.metrics.latency.labels(method, template).observe(time.perf_counter() - start)
