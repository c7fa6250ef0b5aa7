"""The bodies' mappings file: target states (and actions) into each source's spaces.

The default file is ``mappings.yaml`` beside this module (its header says how it is written:
variables with physical roles, explicit per-pair maps, and the joint each actuator drives).
A state mapping is plain data: for each source variable, the target variable that feeds it,
or a constant; APGT reads it (user-given, seed §5.4.1). :meth:`Mappings.action_matrix` reads
the actuators too, for the hand-written candidate maps
(:mod:`workers.core.correspondence.hand_written`). The same env id is mapped by the
identity, whatever the file says.

``python -m workers.core.envs.mappings [FILE]`` checks a file against the installed envs'
observation sizes and prints every map it defines.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

DEFAULT_MAPPINGS = Path(__file__).with_name("mappings.yaml")


@dataclass(frozen=True)
class StateMapping:
    """``m(s_target) -> s_source``: each source variable a target variable or a constant."""

    indices: NDArray[np.int64]
    """Per source variable, the target variable it reads (``-1``: a constant)."""
    constants: NDArray[np.float32]
    """Per source variable, its value where ``indices`` is ``-1``."""
    target_dim: int

    def __call__(self, target_obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """Target observations ``(..., |S_target|)`` as source observations."""
        obs = np.asarray(target_obs, dtype=np.float32)
        if obs.shape[-1] != self.target_dim:
            raise ValueError(
                f"{obs.shape[-1]} target variables, the mapping reads {self.target_dim}"
            )
        mapped = obs[..., np.maximum(self.indices, 0)]
        return np.where(self.indices >= 0, mapped, self.constants).astype(np.float32)

    @classmethod
    def identity(cls, dim: int) -> StateMapping:
        """Every variable to itself."""
        return cls(np.arange(dim), np.zeros(dim, np.float32), dim)

    def describe(self, target_names: list[str], source_names: list[str]) -> dict[str, str]:
        """``{source variable: target variable or constant}``, for people."""
        return {
            name: target_names[i] if i >= 0 else f"{float(c):g}"
            for name, i, c in zip(source_names, self.indices, self.constants, strict=True)
        }


class Mappings:
    """A mappings file: each task's variables and roles, and explicit per-pair maps."""

    def __init__(self, document: dict[str, Any], origin: str = "<mappings>") -> None:
        self.origin = origin
        if not isinstance(document, dict) or not isinstance(document.get("tasks"), dict):
            raise ValueError(f"{origin}: a mappings file has a `tasks` mapping")
        self.variables: dict[str, list[dict[str, Any]]] = {}
        for env_id, variables in document["tasks"].items():
            if not isinstance(variables, list) or not all(
                isinstance(v, dict) and isinstance(v.get("name"), str) for v in variables
            ):
                raise ValueError(f"{origin}: tasks.{env_id} is a list of {{name, role}}")
            self.variables[str(env_id)] = variables
        self.pairs: dict[str, dict[str, dict[str, Any]]] = document.get("pairs") or {}
        for target, sources in self.pairs.items():
            for source, explicit in (sources or {}).items():
                self._check_pair(str(target), str(source), explicit)
        self.bodies: dict[str, str] = {
            str(env_id): str(kind) for env_id, kind in (document.get("bodies") or {}).items()
        }
        self.actuators: dict[str, list[str]] = document.get("actions") or {}
        for env_id, driven in self.actuators.items():
            known = self.names(env_id) if env_id in self.variables else []
            if not isinstance(driven, list) or not all(name in known for name in driven):
                raise ValueError(
                    f"{origin}: actions.{env_id} lists, per actuator, the state variable of "
                    f"the joint it drives (one of tasks.{env_id})"
                )

    @classmethod
    def load(cls, path: str | Path = DEFAULT_MAPPINGS) -> Mappings:
        """Read a mappings file (YAML)."""
        try:
            document = yaml.safe_load(Path(path).read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"{path}: {exc}") from exc
        return cls(document, str(path))

    def names(self, env_id: str) -> list[str]:
        """The task's variable names, in observation order."""
        return [v["name"] for v in self.variables[env_id]]

    def knows(self, env_id: str) -> bool:
        """Whether the file describes ``env_id``'s variables."""
        return env_id in self.variables

    def same_body(self, target: str, source: str) -> bool:
        """Whether the file gives both tasks one kind of body (``bodies``)."""
        kind = self.bodies.get(target)
        return kind is not None and kind == self.bodies.get(source)

    def mapping(self, target: str, source: str, dims: tuple[int, int]) -> StateMapping:
        """The map from ``target``'s states into ``source``'s.

        Args:
            target: The target's env id.
            source: The source's env id.
            dims: ``(|S_target|, |S_source|)`` of the actual spaces (checked).

        Raises:
            KeyError: The file does not describe one of the tasks (and they differ).
            ValueError: The file's variables do not match the spaces.
        """
        if target == source:
            if dims[0] != dims[1]:
                raise ValueError(f"{target} has {dims[0]} and {dims[1]} state variables")
            return StateMapping.identity(dims[0])
        for env_id, dim in ((target, dims[0]), (source, dims[1])):
            if env_id not in self.variables:
                raise KeyError(f"{self.origin} has no state variables for {env_id}")
            if len(self.variables[env_id]) != dim:
                raise ValueError(
                    f"{self.origin}: {env_id} has {len(self.variables[env_id])} variables "
                    f"there, its observations have {dim}"
                )
        target_names = self.names(target)
        explicit = self.pairs.get(target, {}).get(source) or {}
        indices, constants = [], []
        for variable in self.variables[source]:
            feed = explicit.get(variable["name"], _by_role(variable, self.variables[target]))
            if isinstance(feed, str):
                indices.append(target_names.index(feed))
                constants.append(0.0)
            else:
                indices.append(-1)
                constants.append(float(feed))
        return StateMapping(np.asarray(indices), np.asarray(constants, np.float32), dims[0])

    def action_matrix(self, target: str, source: str, dims: tuple[int, int]) -> NDArray[np.float64]:
        """``M`` with ``a_source = M @ a_target``: each source actuator a mean of target ones.

        A source actuator receives the target actuators that drive the target variable its
        own joint's variable reads (:meth:`mapping`), and those that drive a target variable
        of its joint's role that no source variable reads (a duplicated limb: Hopper's thigh
        motor is fed by both of Walker2d's). One that receives none stays at 0.

        Args:
            target: The target's env id.
            source: The source's env id.
            dims: ``(|A_target|, |A_source|)`` of the actual action spaces (checked).

        Raises:
            KeyError: The file lists no actuators for one of the tasks.
            ValueError: The file's actuators do not match the spaces.
        """
        for env_id, dim in ((target, dims[0]), (source, dims[1])):
            if env_id not in self.actuators:
                raise KeyError(f"{self.origin} has no actions for {env_id}")
            listed = len(self.actuators[env_id])
            if listed != dim:
                raise ValueError(f"{self.origin}: {env_id} has {dim} actions, not {listed}")
        state = self.mapping(
            target, source, (len(self.variables[target]), len(self.variables[source]))
        )
        target_names, source_names = self.names(target), self.names(source)
        read = {int(i) for i in state.indices if i >= 0}
        role = {v["name"]: v.get("role") for v in self.variables[target] + self.variables[source]}
        matrix = np.zeros((dims[1], dims[0]))
        for k, joint in enumerate(self.actuators[source]):
            reads = int(state.indices[source_names.index(joint)])
            for j, driven in enumerate(self.actuators[target]):
                u = target_names.index(driven)
                if u == reads or (u not in read and role[driven] == role[joint]):
                    matrix[k, j] = 1.0
            if matrix[k].any():
                matrix[k] /= matrix[k].sum()
        return matrix

    def _check_pair(self, target: str, source: str, explicit: Any) -> None:
        where = f"{self.origin}: pairs.{target}.{source}"
        if target not in self.variables or source not in self.variables:
            raise ValueError(f"{where}: both tasks need their variables under `tasks`")
        if not isinstance(explicit, dict):
            raise ValueError(f"{where} maps source variables to target variables")
        for name, feed in explicit.items():
            if name not in self.names(source):
                raise ValueError(f"{where}: {source} has no variable {name!r}")
            is_number = isinstance(feed, int | float) and not isinstance(feed, bool)
            if not is_number and feed not in self.names(target):
                raise ValueError(f"{where}.{name}: {target} has no variable {feed!r}")


def _by_role(variable: dict[str, Any], target_variables: list[dict[str, Any]]) -> str | float:
    """The first target variable with ``variable``'s role, else its default (0)."""
    for candidate in target_variables:
        if candidate.get("role") is not None and candidate.get("role") == variable.get("role"):
            return str(candidate["name"])
    return float(variable.get("default", 0.0))


def main(argv: list[str] | None = None) -> int:
    """Check a mappings file against the installed envs and print every map as JSON."""
    from workers.core.envs import TaskSpec, probe_task

    args = sys.argv[1:] if argv is None else argv
    mappings = Mappings.load(args[0] if args else DEFAULT_MAPPINGS)
    dims = {e: probe_task(TaskSpec(e)).observation.dim for e in mappings.variables}
    maps = {
        target: {
            source: mappings.mapping(target, source, (dims[target], dims[source])).describe(
                mappings.names(target), mappings.names(source)
            )
            for source in mappings.variables
            if source != target
        }
        for target in mappings.variables
    }
    print(json.dumps(maps, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
