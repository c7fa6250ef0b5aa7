"""Phase lengths of a transfer run, from a named budget (seed §5.4.1 for ``paper``).

``paper`` is the seed's: 10,000 sampling and 10,000 transfer steps in InvertedPendulum and
InvertedDoublePendulum; 50,000 sampling and 100,000 transfer steps in HalfCheetah; 50,000 and
25,000 in the others; E = 4,000 FBO updates; 950,000 target steps in all; ReBA 10 epochs,
models 300 epochs (no early stopping).

``cpu`` divides the phases by 5 (pendulums: 2,000 / 2,000; HalfCheetah 10,000 / 20,000;
others 10,000 / 5,000), E = 1,000, and stops at 20,000 steps for the pendulums (where SAC
learns them on 2 cores) and 60,000 for the others; ReBA 5 epochs but at least 2,000 updates;
models up to 50 epochs with early stopping (patience 5) but at least 2,000 updates. (With a
few thousand rows, the seed's epoch counts are a few hundred updates: too few to learn the
mappings at all, measured in docs/results.md.)

``smoke`` runs every phase with tiny numbers: 300 sampling, 200 transfer, 100 FBO updates,
1,000 steps in all; 1 ReBA epoch, 3 model epochs.

Any field can be overridden (``{"profile": "cpu", "total_steps": 30000}``), and
``reba_variant`` picks the ReBA variant (``"informative"``, the default, or ``"seed-literal"``),
and ``identity_candidate`` whether the identity competes with the learned maps where the
spaces match (:mod:`workers.core.transfer.candidates`; by default on, and off for
``"seed-literal"``, which is then the seed as written).
Every profile aligns at most ``shortlist`` = 5 entries per target (a larger knowledge base is
screened first; ``0``: every entry), and ``device`` says where ReBA, the reward/transition
models and Eq. 5.12 run (``"cpu"`` in every profile; ``"cuda"``, ``"cuda:N"`` or ``"auto"``:
:mod:`workers.core.nn.device`). SAC always runs on the CPU: its networks are small and act one
step at a time.

``transfer_mode`` says how the chosen source gets into the target's learner
(:mod:`workers.core.transfer.modes`): ``"seed"`` is Algorithm 2 as written (the source acts,
the target learns from its data), ``"warm-start"`` (the default) starts the target's actor and
critics as the mapped source, ``"roll-in"`` lets the source act the first part of each
episode. Outside ``"seed"``, the judge (:mod:`workers.core.transfer.judge`) first lets the
``judge_candidates`` best (entry, map) pairs act ``judge_steps`` steps each on the target and
keeps the best one only if it beats the target's own policy; its steps count in
``total_steps``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from workers.core.correspondence.affine import AffineMap
from workers.core.correspondence.fit import DynamicsMapConfig
from workers.core.correspondence.hand_written import hand_written_maps
from workers.core.dataset import DatasetBounds
from workers.core.models.regression import ModelConfig
from workers.core.nn.device import check_device_name
from workers.core.reba.config import VARIANTS, ReBAConfig
from workers.core.sac.config import SACConfig
from workers.core.transfer.mode_names import DEFAULT_MODE, TRANSFER_MODES

PENDULUMS = frozenset({"InvertedPendulumEnv", "InvertedDoublePendulumEnv"})
PROFILES = ("smoke", "cpu", "paper")
JUDGED = 3
"""Candidates the judge lets act by default (outside the ``"seed"`` mode)."""


@dataclass(frozen=True)
class TransferBudget:
    """How long each phase of Algorithm 1 lasts, and the effort of its learned parts."""

    profile: str
    sampling_steps: int
    """``I_preTL``: SAC steps before alignment (Algorithm 1, lines 2-5)."""
    transfer_steps: int
    """``I_TL``: steps acting with the transferred policy (Algorithm 2)."""
    fbo_updates: int
    """``E``: fixed-buffer updates after the transfer period (Algorithm 1, lines 13-15)."""
    total_steps: int
    """Target env steps in all; plain SAC fills the rest."""
    eval_every: int
    """Env steps between evaluations of the learning curve."""
    eval_episodes: int
    """Deterministic episodes per evaluation."""
    reba_epochs: int
    """ReBA epochs per alignment (Table A.2: 10)."""
    reba_min_updates: int
    """At least this many ReBA updates per alignment (more epochs on small data)."""
    model_epochs: int
    """Maximum epochs of the reward/transition models (Table A.1: 300)."""
    model_patience: int | None
    """Early-stopping patience of the models (``None``: none)."""
    model_min_updates: int
    """At least this many updates per model (more epochs on small data)."""
    similarity_actions: int
    """``|A_y|`` of Eq. 5.12."""
    shortlist: int = 5
    """Entries aligned per target at most: a larger knowledge base is screened first and
    only its ``shortlist`` most promising entries get ReBA and Eq. 5.12
    (:mod:`workers.core.transfer.shortlist`); ``0`` aligns every entry."""
    reba_variant: str = "informative"
    """Which ReBA runs (``ReBAConfig.variant``): ``"informative"`` (the default) or
    ``"seed-literal"`` (the seed as written, for replication)."""
    identity_candidate: bool = True
    """Where a source's state and action spaces have the target's sizes, the identity (in env
    units) competes with ReBA's map: the pair's similarity is the better of their Eq. 5.12
    scores and Algorithm 2 acts through the winner (:mod:`workers.core.transfer.candidates`).
    Off: the learned maps only, as in the seed."""
    dynamics_map: bool = True
    """Fit dynamics-consistent affine maps beside ReBA's for every pair, record every
    candidate map's dynamics error, and let the map that agrees best with the source's
    transition model win (:mod:`workers.core.transfer.candidates`). By default on, and off in
    the ``"seed"`` mode and for ``"seed-literal"`` (Eq. 5.12 alone picks the map there)."""
    hand_written_maps: bool = True
    """Between two stock tasks of different bodies, the mappings file's maps
    (:mod:`workers.core.correspondence.hand_written`) compete too, and win their pair
    unless the env-unit identity does (:func:`~workers.core.transfer.candidates.map_by_dynamics`).
    By default on, and off in the ``"seed"`` mode and for ``"seed-literal"``."""
    dynamics_updates: int = 0
    """Adam updates of each matched start's state scales and offsets, by the dynamics both
    ways (:mod:`workers.core.correspondence.refine`); 0 (every profile's default): the
    matched moments as they are, which measured no worse (``docs/simknot-core.md``)."""
    skill_episodes: int = 3
    """Episodes the kept source policy acts through its maps on a separate copy of the
    target, for its skill ratio (:mod:`workers.core.transfer.skill_ratio`); ``0``: not
    measured. They are not steps of the run."""
    device: str = "cpu"
    """Where ReBA, the models and Eq. 5.12 run: ``"cpu"``, ``"cuda"``, ``"cuda:N"`` or
    ``"auto"`` (a GPU where the worker has one). The device each run used is recorded with
    its similarity (``"device"`` in the alignment summaries)."""

    transfer_mode: str = DEFAULT_MODE
    """How the chosen source enters the target's learner: ``"seed"`` (Algorithm 2 as
    written), ``"warm-start"`` or ``"roll-in"`` (:mod:`workers.core.transfer.modes`)."""
    judge_candidates: int = 3
    """Best (entry, map) candidates by Eq. 5.12 that act on the target before the transfer
    period, the best one kept if it beats the target's own policy
    (:mod:`workers.core.transfer.judge`); ``0``: Algorithm 1's choice, unjudged (the
    default of ``"seed"``)."""
    judge_steps: int = 1000
    """Env steps each judged candidate (and the target's own policy) acts; its window's first
    episode is the one scored, cut at this length."""
    bc_weight: float = 1.0
    """``λ`` of the warm start's behaviour-cloning pull toward the source (relative to the
    actor's ``mean|Q|``), falling linearly to 0 over ``transfer_steps``; ``0``: none."""
    bc_updates: int = 2000
    """Behaviour-cloning updates that fit the target's actor to the mapped source where its
    weights cannot be copied (the maps are not the env-unit identity)."""
    critic_warmup: int = 2000
    """Critic-only updates on the buffer after a warm start whose critics are not the
    source's, so they value the actor they were given before it moves."""

    @property
    def judging_steps(self) -> int:
        """Env steps the judge takes in all (the target's own window and each candidate's)."""
        if self.judge_candidates == 0:
            return 0
        return (1 + self.judge_candidates) * self.judge_steps

    def __post_init__(self) -> None:
        if self.sampling_steps < 1:
            raise ValueError("sampling_steps must be at least 1 (alignment needs data)")
        for name in (
            "transfer_steps",
            "fbo_updates",
            "total_steps",
            "eval_every",
            "reba_epochs",
            "model_epochs",
            "shortlist",
            "judge_candidates",
            "bc_updates",
            "critic_warmup",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be non-negative")
        if self.transfer_mode not in TRANSFER_MODES:
            raise ValueError(
                f"unknown transfer_mode {self.transfer_mode!r}; "
                f"use one of {', '.join(TRANSFER_MODES)}"
            )
        if self.judge_steps < 1:
            raise ValueError("judge_steps must be at least 1")
        if not self.bc_weight >= 0:
            raise ValueError("bc_weight must be non-negative")
        if self.sampling_steps + self.transfer_steps > self.total_steps:
            raise ValueError(
                f"sampling ({self.sampling_steps}) + transfer ({self.transfer_steps}) steps "
                f"exceed total_steps ({self.total_steps})"
            )
        if self.eval_episodes < 1 or self.similarity_actions < 1:
            raise ValueError("eval_episodes and similarity_actions must be at least 1")
        if self.reba_variant not in VARIANTS:
            raise ValueError(
                f"unknown reba_variant {self.reba_variant!r}; use one of {', '.join(VARIANTS)}"
            )
        if not isinstance(self.identity_candidate, bool):
            raise ValueError("identity_candidate must be true or false")
        if not isinstance(self.dynamics_map, bool) or not isinstance(self.hand_written_maps, bool):
            raise ValueError("dynamics_map and hand_written_maps must be true or false")
        if self.dynamics_updates < 0 or self.skill_episodes < 0:
            raise ValueError("dynamics_updates and skill_episodes must be at least 0")
        check_device_name(self.device)

    def check_judging_fits(self) -> None:
        """Refuse a run that judges when the judge's windows do not fit in ``total_steps``.

        Asked by a run that will judge (``simknot`` with entries), before it starts: the
        others never take the judge's steps, so a budget is not refused for them.

        Raises:
            ValueError: sampling + judging + transfer steps exceed ``total_steps``.
        """
        before = self.sampling_steps + self.judging_steps + self.transfer_steps
        if before > self.total_steps:
            raise ValueError(
                f"sampling ({self.sampling_steps}) + judging ({self.judging_steps}: "
                f"{1 + self.judge_candidates} windows of {self.judge_steps}) + transfer "
                f"({self.transfer_steps}) steps exceed total_steps ({self.total_steps}); "
                "lower judge_steps or judge_candidates (0: no judge)"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def sac_config(self, base: SACConfig | None = None) -> SACConfig:
        """``base`` (Table A.3 by default) with this budget's evaluation cadence."""
        return dataclasses.replace(
            base or SACConfig(), eval_every=self.eval_every, eval_episodes=self.eval_episodes
        )

    def reba_config(self, base: ReBAConfig | None = None) -> ReBAConfig:
        """``base`` (this budget's ``reba_variant`` by default) with its training length."""
        return dataclasses.replace(
            base or ReBAConfig.variant(self.reba_variant),
            epochs=self.reba_epochs,
            min_updates=self.reba_min_updates,
            device=self.device,
        )

    def dynamics_map_config(self) -> DynamicsMapConfig | None:
        """The dynamics-consistent fit's settings (``None``: ``dynamics_map`` is off)."""
        if not self.dynamics_map:
            return None
        return DynamicsMapConfig(updates=self.dynamics_updates, model_epochs=self.model_epochs)

    def candidate_maps(self) -> tuple[str, ...]:
        """The maps that may stand in for ReBA's (:mod:`workers.core.transfer.candidates`)."""
        return (
            (("identity_env",) if self.identity_candidate else ())
            + (("dynamics",) if self.dynamics_map else ())
            + (("hand_written",) if self.hand_written_maps else ())
        )

    def hand_written(
        self, target_env: str, source_env: str, source: DatasetBounds, target: DatasetBounds
    ) -> tuple[AffineMap, AffineMap] | None:
        """The pair's hand-written maps (``None``: off, or the mappings file has none)."""
        if not self.hand_written_maps:
            return None
        return hand_written_maps(target_env, source_env, source, target)

    def model_config(self) -> ModelConfig:
        """Table A.1 with this budget's training length."""
        return ModelConfig(
            epochs=self.model_epochs,
            patience=self.model_patience,
            min_updates=self.model_min_updates,
            device=self.device,
        )


PHASES: dict[str, dict[str, tuple[int, int, int]]] = {
    # profile -> task group -> (sampling_steps, transfer_steps, total_steps)
    "paper": {
        "pendulum": (10_000, 10_000, 950_000),
        "HalfCheetahEnv": (50_000, 100_000, 950_000),
        "other": (50_000, 25_000, 950_000),
    },
    "cpu": {
        "pendulum": (2_000, 2_000, 20_000),
        "HalfCheetahEnv": (10_000, 20_000, 60_000),
        "other": (10_000, 5_000, 60_000),
    },
    "smoke": {
        "pendulum": (300, 200, 1000),
        "HalfCheetahEnv": (300, 200, 1000),
        "other": (300, 200, 1000),
    },
}
EFFORT: dict[str, dict[str, Any]] = {
    "paper": {
        "fbo_updates": 4000,
        "eval_every": 10_000,
        "eval_episodes": 10,
        "reba_epochs": 10,
        "reba_min_updates": 0,
        "model_epochs": 300,
        "model_patience": None,
        "model_min_updates": 0,
        "similarity_actions": 10,
        "judge_steps": 1000,
        "bc_updates": 5000,
        "critic_warmup": 5000,
        "dynamics_updates": 0,
        "skill_episodes": 5,
    },
    "cpu": {
        "fbo_updates": 1000,
        "eval_every": 1000,
        "eval_episodes": 5,
        "reba_epochs": 5,
        "reba_min_updates": 2000,
        "model_epochs": 50,
        "model_patience": 5,
        "model_min_updates": 2000,
        "similarity_actions": 10,
        "judge_steps": 1000,
        "bc_updates": 2000,
        "critic_warmup": 2000,
        "dynamics_updates": 0,
        "skill_episodes": 3,
    },
    "smoke": {
        "fbo_updates": 100,
        "eval_every": 250,
        "eval_episodes": 2,
        "reba_epochs": 1,
        "reba_min_updates": 0,
        "model_epochs": 3,
        "model_patience": None,
        "model_min_updates": 0,
        "similarity_actions": 4,
        "judge_steps": 25,
        "bc_updates": 50,
        "critic_warmup": 50,
        "dynamics_updates": 0,
        "skill_episodes": 1,
    },
}
JUDGE_STEPS_PENDULUM = {"paper": 1000, "cpu": 250, "smoke": 25}
"""A pendulum's judged window is shorter: a balancing policy's episode lasts the whole 1,000
steps, and the cpu profile's 20,000 steps in all cannot spend 4,000 of them judging."""


def _defaults(profile: str, env_family: str) -> dict[str, Any]:
    if profile not in PHASES:
        raise ValueError(f"unknown budget profile {profile!r}; use one of {', '.join(PROFILES)}")
    group = (
        "pendulum"
        if env_family in PENDULUMS
        else (env_family if env_family in PHASES[profile] else "other")
    )
    sampling, transfer, total = PHASES[profile][group]
    effort = dict(EFFORT[profile])
    if group == "pendulum":
        effort["judge_steps"] = JUDGE_STEPS_PENDULUM[profile]
    return {
        "sampling_steps": sampling,
        "transfer_steps": transfer,
        "total_steps": total,
        **effort,
        "shortlist": 5,
        "reba_variant": "informative",
        "identity_candidate": None,  # resolved in budget_for: off for "seed-literal"
        "dynamics_map": None,  # resolved in budget_for: off for "seed" and "seed-literal"
        "hand_written_maps": None,  # likewise
        "device": "cpu",
        "transfer_mode": DEFAULT_MODE,
        "judge_candidates": None,  # resolved in budget_for: 0 for "seed", else 3
        "bc_weight": 1.0,
    }


def budget_for(budget: str | dict[str, Any], env_family: str) -> TransferBudget:
    """The budget named ``budget`` (or an object ``{"profile": ..., <overrides>}``)."""
    overrides = {"profile": budget} if isinstance(budget, str) else dict(budget)
    profile = str(overrides.pop("profile", "cpu"))
    overrides.pop("discrete", None)  # discrete tasks' episodes (workers.core.tabular.budget)
    values = _defaults(profile, env_family)
    unknown = sorted(set(overrides) - set(values))
    if unknown:
        raise ValueError(f"unknown budget fields: {', '.join(unknown)}")
    values.update(overrides)
    if values["identity_candidate"] is None:
        values["identity_candidate"] = values["reba_variant"] != "seed-literal"
    if values["judge_candidates"] is None:
        values["judge_candidates"] = 0 if values["transfer_mode"] == "seed" else JUDGED
    as_the_seed = values["transfer_mode"] == "seed" or values["reba_variant"] == "seed-literal"
    for switch in ("dynamics_map", "hand_written_maps"):
        if values[switch] is None:
            values[switch] = not as_the_seed
    return TransferBudget(profile=profile, **values)
