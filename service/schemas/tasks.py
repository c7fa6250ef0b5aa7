"""Task bodies."""

from __future__ import annotations

import math
from datetime import datetime
from typing import Annotated, Any, Final, Literal

from pydantic import Field, ValidatorFunctionWrapHandler, WrapValidator, model_validator
from pydantic_core import PydanticCustomError

from contract.common import FiniteFloat, Input, JsonObject, Name, Output

Reward = Literal["default", "dense", "sparse"]

MAX_GRID_VARIABLES: Final = 32
MAX_GRID_CELLS: Final = 10_000_000
MAX_ACTION_LEVELS: Final = 10_000_000


class DiscretizeGrid(Input):
    """A uniform grid over the raw observation variables (one entry per variable).

    ``bins[i]`` cells between ``low[i]`` and ``high[i]`` (``1`` ignores the variable); ``actions``
    evenly spaced levels per action variable of a continuous action space (``null`` keeps the
    action space).
    """

    bins: list[Annotated[int, Field(ge=1, strict=True)]] = Field(
        min_length=1, max_length=MAX_GRID_VARIABLES, examples=[[10, 10]]
    )
    low: list[FiniteFloat] = Field(
        min_length=1, max_length=MAX_GRID_VARIABLES, examples=[[-1.2, -0.07]]
    )
    high: list[FiniteFloat] = Field(
        min_length=1, max_length=MAX_GRID_VARIABLES, examples=[[0.6, 0.07]]
    )
    actions: Annotated[int, Field(ge=2, le=MAX_ACTION_LEVELS, strict=True)] | None = None

    @model_validator(mode="after")
    def _consistent(self) -> DiscretizeGrid:
        lengths = (len(self.bins), len(self.low), len(self.high))
        if len(set(lengths)) != 1:
            raise ValueError(
                "bins, low and high need one entry per observation variable; got "
                f"{lengths[0]}, {lengths[1]} and {lengths[2]}"
            )
        for index, (low, high) in enumerate(zip(self.low, self.high, strict=True)):
            if not low < high:
                raise ValueError(f"low[{index}] ({low}) must be less than high[{index}] ({high})")
        cells = math.prod(self.bins)
        if cells > MAX_GRID_CELLS:
            raise ValueError(f"the grid has {cells} cells; at most {MAX_GRID_CELLS:,} are allowed")
        return self


def _check_discretize(value: Any, handler: ValidatorFunctionWrapHandler) -> Any:
    """``null``, ``"seed"`` or a grid object.

    Errors point inside the grid (``discretize.bins[1]``), without the union members' names.
    """
    if value is None or (isinstance(value, str) and value == "seed"):
        return value
    if isinstance(value, dict):
        return DiscretizeGrid.model_validate(value)
    if isinstance(value, DiscretizeGrid):
        return handler(value)
    raise PydanticCustomError(
        "discretize",
        'discretize is null, "seed" or an object with bins, low, high (and actions); got {got}',
        {"got": repr(value)[:100]},
    )


Discretize = Annotated[
    Literal["seed"] | DiscretizeGrid | None,
    WrapValidator(_check_discretize),
    Field(examples=[None, "seed", {"bins": [10, 10], "low": [-1.2, -0.07], "high": [0.6, 0.07]}]),
]
"""How a worker discretises the task: ``null`` (as it is), ``"seed"`` (the seed's Table 4.1
grids) or a :class:`DiscretizeGrid`."""


class TaskCreate(Input):
    """A task to register: any Gymnasium env id (``module:Id`` for third-party ones).

    ``discretize`` makes a worker learn it as a discrete task (tabular Q-learning, Chapter 4's
    similarity): ``"seed"`` for the seed's grids, or a grid object.
    """

    name: Name
    env_id: str = Field(min_length=1, max_length=300, examples=["InvertedPendulum-v5"])
    env_kwargs: JsonObject = Field(default_factory=dict)
    reward: Reward = "default"
    threshold: FiniteFloat | None = None
    discretize: Discretize = None


def discretize_json(value: str | DiscretizeGrid | None) -> str | dict[str, Any] | None:
    """``discretize`` as stored and sent to workers (plain JSON)."""
    if isinstance(value, DiscretizeGrid):
        return value.model_dump(mode="json")
    return value


class TaskOut(Output):
    """A registered task.

    ``status`` is ``probing`` until a worker has read its spaces, then ``ready`` (with
    ``spaces`` and ``kind``: ``continuous``, ``discrete`` or ``hybrid``) or ``invalid`` (with
    ``error``).
    """

    id: int
    name: str
    env_id: str
    env_kwargs: dict[str, Any]
    reward: str
    threshold: float | None
    discretize: Discretize = None
    status: str
    kind: str | None
    spaces: dict[str, Any] | None
    error: str | None
    probe_job_id: int | None = None
    created_at: datetime
