"""A finished lifelong sequence written over the worker API (for the dashboard's tests).

What a real worker would have posted, without training anything; the dashboard's tests and
its benchmark (``bench/dashboard.py``) use it.

``write_sequence`` plays the worker of a ``POST /sequences`` job: it starts the job, and for
each step posts a transfer and a scratch run per seed with an ``episode_return`` curve of
``points`` points, consolidates an entry, writes the step's similarity row (against the entries
before it), Eq. 6.1, jumpstart, forgetting records and phase boundaries, then succeeds the job.

The curves are generated: a logistic learning curve from a near-zero start to the task's
plateau (IDP's 9,359 in the seed's units), per-episode Gaussian noise of 5 % of the plateau
and, in 2 % of episodes, a failure that drops the return to a tenth: the spikes that a
downsampler must keep. The page's cost depends on how many points there are, not on how
they were made.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Any

import httpx

from workers.core.transfer.skill_check import SkillCheck, beats_all

MUJOCO = [
    ("ip-dense", "InvertedPendulum-v5", "dense"),
    ("idp", "InvertedDoublePendulum-v5", "default"),
    ("halfcheetah", "HalfCheetah-v5", "default"),
    ("hopper", "Hopper-v5", "default"),
    ("walker2d", "Walker2d-v5", "default"),
    ("swimmer", "Swimmer-v5", "default"),
]
BATCH = 50_000  # points per metrics POST (the service takes up to 100,000)


@dataclass
class Written:
    """Ids of what ``write_sequence`` made."""

    sequence_id: int
    job_id: int
    knowledge_base_id: int
    entry_ids: list[int] = field(default_factory=list)
    run_ids: list[int] = field(default_factory=list)


def learning_curve(points: int, plateau: float, rng: random.Random, lift: float) -> list[float]:
    """``points`` episode returns rising to ``plateau``; ``lift`` moves the rise earlier."""
    values = []
    for i in range(points):
        x = i / max(points - 1, 1)
        mean = plateau / (1.0 + math.exp(-12.0 * (x - 0.45 + lift)))
        value = mean + rng.gauss(0.0, 0.05 * plateau)
        if rng.random() < 0.02:
            value *= 0.1
        values.append(value)
    return values


def _post(client: httpx.Client, path: str, body: Any, **headers: str) -> Any:
    response = client.post(path, json=body, headers=headers)
    if response.status_code not in (200, 201, 202):
        raise RuntimeError(f"POST {path}: {response.status_code} {response.text[:300]}")
    return response.json()


def _run(worker: httpx.Client, job_id: int, name: str, seed: int, values: list[float]) -> int:
    config = {"seed": seed, "method": "simknot" if name.endswith("transfer") else "sac"}
    run = _post(worker, "/api/v1/worker/runs", {"job_id": job_id, "name": name, "seed": seed,
                                                "config": config})  # fmt: skip
    steps = [i * 10 for i in range(len(values))]
    for start in range(0, len(values), BATCH):
        batch = {"key": "episode_return", "steps": steps[start : start + BATCH],
                 "values": values[start : start + BATCH]}  # fmt: skip
        _post(worker, f"/api/v1/worker/runs/{run['id']}/metrics", {"series": [batch]})
    return int(run["id"])


def write_sequence(
    user: httpx.Client,
    worker: httpx.Client,
    n_steps: int = 6,
    seeds: tuple[int, ...] = (0, 1),
    points: int = 1000,
    name: str = "dashboard",
    finish: bool = True,
    method: str = "simknot",
) -> Written:
    """A sequence of ``n_steps`` MuJoCo tasks, as a worker would have written it.

    Args:
        user: A client with the user token (``base_url`` set).
        worker: A client with the worker token.
        n_steps: Steps (at most 6: one per MuJoCo task).
        seeds: The seeds; each step gets a transfer and a scratch run per seed.
        points: Points per curve.
        name: The sequence's name.
        finish: Succeed the job at the end (else it stays running).
        method: ``"apgt"`` writes APGT steps: no similarity row, ``metrics.apgt`` with every
            earlier entry as a source and each seed's selections (the latest entry chosen
            twice out of three).
    """
    rng = random.Random(0)
    tasks = [{"name": n, "env_id": e, "reward": r} for n, e, r in MUJOCO[:n_steps]]
    body = {"name": name, "tasks": tasks, "budget": "smoke", "seeds": list(seeds), "method": method}
    created = _post(user, "/api/v1/sequences", body)
    sequence = user.get(f"/api/v1/sequences/{created['id']}").json()
    job_id, kb_id = created["job_id"], created["knowledge_base_id"]
    written = Written(sequence_id=created["id"], job_id=job_id, knowledge_base_id=kb_id)
    _post(worker, f"/api/v1/worker/jobs/{job_id}/start", {"worker": "dashboard-data"})
    end = (points - 1) * 10
    for step in sequence["steps"]:
        position = step["position"]
        ids = {
            kind: [
                _run(worker, job_id, f"step-{position}:{kind}", seed,
                     learning_curve(points, 9359.0, rng, 0.1 if kind == "transfer" else 0.0))
                for seed in seeds
            ]
            for kind in ("transfer", "baseline")
        }  # fmt: skip
        written.run_ids += ids["transfer"] + ids["baseline"]
        source = written.entry_ids[-1] if written.entry_ids else None
        entry = _post(
            worker, f"/api/v1/worker/knowledge-bases/{kb_id}/entries",
            {"task_id": step["task_id"], "n_transitions": end, "final_return": 9000.0 + position,
             "job_id": job_id, "metadata": {
                 "name": tasks[position]["name"], "transferred_from": source,
                 # About what an entry of this size holds (docs/simknot-core.md).
                 "storage": {"n_stored": end, "subsample": None, "memory_bytes": 200 * end,
                             "disk_bytes": 90 * end}}},
            **{"Idempotency-Key": f"{name}-{created['id']}-entry-{position}"},
        )  # fmt: skip
        metrics = _step_metrics(position, end, ids, written.entry_ids)
        if method == "apgt":
            metrics["apgt"] = _apgt_record(written.entry_ids, len(seeds), end)
        update = {
            "status": "succeeded",
            "phase": "done",
            "job_id": job_id,
            "source_entry_id": source,
            "entry_id": entry["id"],
            "similarity": {} if method == "apgt" else {
                str(e): round(0.6 + 0.05 * ((position + j) % 5), 4)
                for j, e in enumerate(written.entry_ids)},
            "total_reward_ratio": round(0.05 * position, 4),
            "metrics": metrics,
        }  # fmt: skip
        if method != "apgt" and written.entry_ids and position == n_steps - 1:
            update["similarity_details"] = {str(written.entry_ids[0]): _identity_details(seeds)}
        path = f"/api/v1/worker/sequences/{created['id']}/steps/{position}"
        response = worker.patch(path, json=update)
        if response.status_code != 200:
            raise RuntimeError(f"PATCH {path}: {response.status_code} {response.text[:300]}")
        written.entry_ids.append(int(entry["id"]))
        worker.post(f"/api/v1/worker/jobs/{job_id}/heartbeat",
                    json={"worker": "dashboard-data", "progress": (position + 1) / n_steps,
                          "phase": "training"})  # fmt: skip
    if finish:
        _post(worker, f"/api/v1/worker/jobs/{job_id}/succeed", {"result": {"steps": n_steps}})
    return written


def _identity_details(seeds: tuple[int, ...]) -> dict[str, Any]:
    """A cell whose every seed took an identity map over a collapsed learned state map."""
    space = {"reconstruction_ratio": 0.2, "mapped_spread": 1.0, "code_cosine": 0.5,
             "collapsed": False}  # fmt: skip
    return {
        "seeds": len(seeds), "score_std": 0.01,
        "reference_scores": {"collapse": 0.6, "uniform": 0.3, "identity": 0.8,
                             "identity_env": 0.7},
        "margin": 0.2,
        "diagnostics": {"states": {**space, "reconstruction_ratio": 1.0, "collapsed": True},
                        "actions": space},
        "collapsed": False, "identity_seeds": len(seeds),
    }  # fmt: skip


def _apgt_record(earlier: list[int], n_seeds: int, end: int) -> dict[str, Any]:
    """``metrics.apgt`` of a step with ``earlier`` entries: three selections per seed."""
    sources = [str(e) for e in earlier]
    selections: list[dict[str, Any]] = []
    for seed_index in range(n_seeds if sources else 0):
        for k, step in enumerate((end // 3, 2 * end // 3, end)):
            chosen = sources[-1] if k < 2 or len(sources) == 1 else sources[0]
            distances = {e: (1.0 if e == chosen else 2.0 + j) for j, e in enumerate(sources)}
            selections.append({"step": step, "seed_index": seed_index, "chosen": chosen,
                               "distances": distances, "n_states": 1000})  # fmt: skip
    return {"sources": sources, "skipped": {}, "selections": selections,
            "config": {"archive_episodes": 10}}  # fmt: skip


def _skill_check(position: int, start: int, end: int, n_seeds: int) -> dict[str, Any]:
    """``metrics.skill_check``: odd steps' policies beat both trivial ones, even only random."""
    lift = 110.0 if position % 2 else 50.0
    returns = [[-100.0 + lift + seed + k for k in range(4)] for seed in range(n_seeds)]
    references = {
        "random": [-100.0 + k for k in range(10)],
        "constant": [-2.0 + k / 10 for k in range(10)],
    }
    verdicts = [beats_all(r, references) for r in returns]
    check = SkillCheck((start, end), returns, references, [v for v, _ in verdicts],
                       [p for _, p in verdicts])  # fmt: skip
    return check.to_dict()


def _verdicts(position: int, earlier: list[int], n_seeds: int) -> list[dict[str, Any]]:
    """``metrics.judge``: odd steps keep the latest entry's candidate, even steps refuse all.

    Each seed's own policy returns 100; the latest entry's identity candidate 150 (+ seed) on
    odd steps and 50 on even ones; an older entry's learned-map candidate 20.
    """
    own = 100.0
    verdicts = []
    for seed in range(n_seeds):
        candidates = [
            {"entry_id": earlier[-1], "mapping": "identity_env", "score": 0.9,
             "episode_return": own + (50.0 if position % 2 else -50.0) + seed},
            {"entry_id": earlier[0], "mapping": "reba", "score": 0.8, "episode_return": own - 80.0},
        ]  # fmt: skip
        chosen = 0 if position % 2 else None
        verdicts.append({"own_return": own, "candidates": candidates, "chosen": chosen,
                         "refused": chosen is None})  # fmt: skip
    return verdicts


def _step_metrics(
    position: int, end: int, ids: dict[str, list[int]], earlier: list[int]
) -> dict[str, Any]:
    sampling, transfer = end // 10, end // 5
    return {
        "transferred": bool(earlier),
        "guard": None,
        "jumpstart": 100.0 + position,
        "scratch_jumpstart": 90.0,
        "phases": [
            {"name": "sampling", "start_step": 0, "end_step": sampling},
            {"name": "transfer", "start_step": sampling, "end_step": transfer},
            {"name": "fbo", "start_step": transfer, "end_step": transfer, "updates": 100},
            {"name": "training", "start_step": transfer, "end_step": end},
        ],
        "skill_check": _skill_check(position, sampling, transfer, len(ids["transfer"]))
        if earlier
        else None,
        "transfer_mode": "warm-start",
        "judge": _verdicts(position, earlier, len(ids["transfer"])) if earlier else None,
        "transfer_run_ids": ids["transfer"],
        "baseline_run_ids": ids["baseline"],
        "forgetting": [
            {
                "entry_id": e,
                "stored_return": 9000.0,
                "current_return": 8900.0 - 10 * i,
                "change": -100.0 - 10 * i,
            }
            for i, e in enumerate(earlier)
        ],
    }
