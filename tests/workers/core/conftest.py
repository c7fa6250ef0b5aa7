"""Fixtures of every test of the algorithm core (``tests/workers/core/**``)."""

import pytest
import torch


@pytest.fixture(autouse=True, scope="session")
def one_thread() -> None:
    """One intra-op thread: fast on tiny tensors, and reductions in a fixed order.

    Session scope, so that it is in effect before any module-scoped fixture trains a model.
    """
    torch.set_num_threads(1)
