"""Fixtures shared by the worker-side tests."""

from tests.workers.live_service import service

__all__ = ["service"]
