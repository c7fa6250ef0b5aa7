"""Table 5.1 and Figs. 5.7–5.8: five methods on each target against one knowledge base.

For every target and method (``simknot``, ``simknot-lss``, ``sac``, ``sac-fbo``, ``apgt``) one
run of all ``--seeds`` stacked, at the ``--budget`` profile (each target's phases; APGT reads
only ``total_steps`` and the evaluation cadence). Each cell is written to
``OUT/<target>/<method>.json`` as soon as it ends (the steps, each seed's curve, the sources
chosen, the seconds), and an existing cell is not run again, so a long run resumes where it
stopped. Then, per target, the methods' mean ± std curves and Table 5.1's significant top
periods (the seed's rule: curves smoothed with a centred window of 15 points, the top method
significantly above every other by Welch's t-test at p = 0.05;
``workers.core.metrics.dominance_periods``), and a figure of the curves.

The knowledge base must hold the sources with their critics (APGT needs them): the six
200k-step sources of ``experiments/fig56_sources.sh`` added with ``simknot kb add``. Prints one JSON
document (also ``OUT/table51.json``)::

    nice python -m experiments.table51 --kb runs/fig56/work/kb --out runs/table51 --seeds 0,1,2,3,4

Within a target, SimKnoT LSS reuses the (entry, seed) alignments SimKnoT MSS computed on the
same data, and a cell stopped while aligning resumes from the pairs it had aligned: each pair
is kept in ``--pairs`` (:class:`SharedAlignments`; a cell records how many it reused in
``reused_alignments``).

``--summary-only`` summarises the cells already written (a method without a cell is left out
of its target) and runs nothing; ``--markdown`` also prints the table beside the seed's
(:mod:`experiments.table51_report`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy import stats

from bench.ppo_reference import evaluation_returns
from experiments.fig56 import TASKS
from experiments.table51_report import figure, markdown
from workers.core.apgt import run_apgt
from workers.core.envs import TaskSpec, make_env, task_family
from workers.core.knowledge import KnowledgeBase, KnowledgeEntry, PreparedData
from workers.core.methods import METHODS
from workers.core.metrics import dominance_periods, total_reward, total_reward_ratio
from workers.core.models.regression import Regressors
from workers.core.run_info import run_metadata
from workers.core.sac import Callback, ProgressEvent, TrainingEvent
from workers.core.similarity.dynamics import SimilarityResult
from workers.core.transfer import TransferHooks, TransferRequest, budget_for, run_transfer
from workers.core.transfer.pairwise import PairAlignment, PairInputs, PairResult, align_and_score
from workers.core.transfer.simknot import Report, ScoringRequest
from workers.core.transfer.skill_check import returns_within

TARGETS = TASKS
"""The six MuJoCo tasks, by Fig. 5.6's labels."""
SOURCE_FREE = ("sac", "sac-fbo")
"""Methods whose cells do not depend on the knowledge base."""


class SharedAlignments:
    """An entry scorer that aligns each (entry, seed, target data) pair once per process.

    SimKnoT MSS and LSS run the same sampling phase on the same seeds, so on one machine their
    target data and models are equal to the last bit, and with a shortlist of 5 of 6 entries
    they align 4 of the same 5 entries per seed. ReBA and Eq. 5.12 are deterministic for equal
    inputs, so the second cell reuses the first one's results instead of recomputing them. The
    key hashes everything a pair's result depends on (the target's arrays and models, the
    entry, the seed, the ReBA settings, the number of actions), so a pair whose inputs differ
    in any bit is aligned again.

    With a ``directory`` every pair is also written there as it is aligned (its networks'
    state_dicts, its Eq. 5.12 result and diagnostics, under its key), so a cell stopped in its
    aligning phase (a SimKnoT cell aligns 25 pairs at about 2 minutes each) resumes from the
    pairs it had: on the same machine the key, and so the result, is the same.
    """

    def __init__(
        self,
        score_pair: Callable[..., PairResult] = align_and_score,
        directory: Path | None = None,
    ) -> None:
        self.score_pair = score_pair
        self.directory = directory
        self.pairs: dict[str, PairResult] = {}
        self.reused = 0

    def _stored(self, key: str, entry_id: str) -> PairResult | None:
        """The pair as written under ``key`` in ``directory`` (``None``: not there)."""
        folder = None if self.directory is None else self.directory / key
        if folder is None or not (folder / "pair.json").exists():
            return None
        record = json.loads((folder / "pair.json").read_text())
        alignment = PairAlignment.load(folder)
        alignment.diagnostics, alignment.seconds = record["diagnostics"], record["seconds"]
        return PairResult(entry_id, SimilarityResult.from_dict(record["similarity"]), alignment)

    def _store(self, key: str, pair: PairResult) -> None:
        if self.directory is None:
            return
        folder = self.directory / key
        pair.alignment.save(folder)
        alignment = pair.alignment
        record = {"entry_id": pair.entry_id, "similarity": pair.similarity.to_dict(),
                  "diagnostics": alignment.diagnostics, "seconds": alignment.seconds}  # fmt: skip
        text = json.dumps(record, default=lambda v: v.item())  # numpy scalars in diagnostics
        partial = folder / "pair.json.partial"
        partial.write_text(text)
        partial.replace(folder / "pair.json")  # last, and whole: marks the pair complete

    def __call__(
        self, request: ScoringRequest, report: Report, stop: Callable[[], bool]
    ) -> list[dict[str, PairResult]]:
        """Per seed, entry id → its alignment and score (``EntryScorer``)."""
        rows: list[dict[str, PairResult]] = [{} for _ in request.seeds]
        n_pairs = len(request.seeds) * len(request.entries)
        for e_index, entry in enumerate(request.entries):
            source: tuple[PreparedData, Regressors] | None = None  # read once, if needed
            for index, seed in enumerate(request.seeds):
                report("aligning", e_index * len(request.seeds) + index, n_pairs)
                key = self.key(request, index, entry.id)
                stored = None if key in self.pairs else self._stored(key, entry.id)
                if stored is not None:
                    self.pairs[key] = stored
                if key in self.pairs:
                    self.reused += 1
                else:
                    if source is None:
                        neighbours = request.reba.needs_neighbours
                        source = entry.prepared(neighbours=neighbours), entry.source_models()
                    inputs = PairInputs(
                        *source, request.targets[index], request.target_models[index],
                        request.budget.similarity_actions, seed, stop,
                    )  # fmt: skip
                    self.pairs[key] = self.score_pair(
                        entry.id, inputs, request.reba, request.budget.dynamics_map_config(),
                        request.hand_written(entry, index),
                    )  # fmt: skip
                    if not stop():  # a stopped pair is not a result
                        self._store(key, self.pairs[key])
                rows[index][entry.id] = self.pairs[key]
        return rows

    @staticmethod
    def key(request: ScoringRequest, index: int, entry_id: str) -> str:
        """What the pair's result depends on, hashed."""
        target, models = request.targets[index], request.target_models[index]
        digest = hashlib.sha256()
        for array in (target.obs, target.actions, target.rewards, target.next_obs):
            digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(models.nets.flat.detach().cpu().numpy().tobytes())
        dynamics = request.budget.dynamics_map_config()
        hand_written = request.budget.hand_written_maps and request.target_env
        settings = [entry_id, request.seeds[index], request.reba.to_dict(),
                    request.budget.similarity_actions,
                    None if dynamics is None else dynamics.to_dict(),
                    hand_written or None]  # fmt: skip
        digest.update(json.dumps(settings, sort_keys=True).encode())
        return digest.hexdigest()


def phase_printer(label: str) -> Callback:
    """A callback printing ``progress: <label> <phase> done/total`` on stderr.

    One line per phase and per tenth of it: a SimKnoT cell runs for half an hour.
    """
    shown: dict[str, int] = {}

    def on_event(event: TrainingEvent) -> None:
        if not isinstance(event, ProgressEvent) or event.total <= 0:
            return
        tenth = 10 * event.done // event.total
        if shown.get(event.phase) != tenth:
            shown[event.phase] = tenth
            print(f"progress: {label} {event.phase} {event.done}/{event.total}", file=sys.stderr)

    return on_event


def run_cell(
    task: TaskSpec, method: str, entries: list[KnowledgeEntry], budget: Any, seeds: list[int],
    label: str = "", shared: SharedAlignments | None = None,
) -> dict[str, Any]:  # fmt: skip
    """One (target, method): every seed's curve and what it transferred from.

    ``shared`` carries the pairs aligned by an earlier cell of the same target; the cell
    records how many of its pairs it reused.
    """
    started = time.perf_counter()
    progress = phase_printer(label or method)
    if method == "apgt":
        result = run_apgt(task, entries, budget, seeds, callback=progress)
        trainer, chosen = result.trainer, result.chosen()
        extra: dict[str, Any] = {"skipped": result.skipped}
    else:
        reused_before = 0 if shared is None else shared.reused
        transfer = run_transfer(
            TransferRequest(task, entries, method, budget, seeds),
            TransferHooks(callback=progress, score_entries=shared),
        )
        trainer, chosen = transfer.trainer, transfer.chosen
        reused = 0 if shared is None else shared.reused - reused_before
        extra = {"phases": [vars(p) for p in transfer.phases], "reused_alignments": reused}
    trainer.close()
    names = {e.id: e.meta["task"]["env_id"] + "/" + e.meta["task"]["reward"] for e in entries}
    return {
        "steps": trainer.curve.steps,
        "curves": trainer.curve.mean_returns().T.tolist(),  # (seeds, points)
        "chosen": [None if c is None else names.get(c, c) for c in chosen],
        # every training episode of every seed: (end step, return, length)
        "episodes": [[list(e) for e in seed] for seed in trainer.episodes],
        "seconds": time.perf_counter() - started,
        **extra,
    }


def period_returns_over_seeds(
    episodes: list[list[list[float]]], start: int, end: int
) -> dict[str, Any]:
    """The returns of the training episodes that ran wholly inside steps ``(start, end]``.

    In SimKnoT's transfer period those are the episodes the transferred policy
    ``π_src(f⁻¹(g(s)))`` acted in from the first step to the last, so their returns say whether
    the mapped policy carries the source's skill on the target (the evaluation curve cannot:
    it scores the target's own actor). An episode is ``(end step, return, length)``; per seed the
    mean return of its episodes (``None`` where a seed ran none wholly inside), then the mean
    and std over the seeds that ran one.
    """
    per_seed: list[float | None] = []
    counts: list[int] = []
    for seed in episodes:
        inside = returns_within(seed, start, end)
        counts.append(len(inside))
        per_seed.append(float(np.mean(inside)) if inside else None)
    measured = np.array([r for r in per_seed if r is not None])
    return {
        "per_seed": per_seed,
        "episodes": counts,
        "mean": float(measured.mean()) if measured.size else None,
        "std": float(measured.std(ddof=1)) if measured.size > 1 else None,
    }


def kb_fingerprint(entries: list[KnowledgeEntry]) -> list[str]:
    """What the knowledge base's sources are: task, transitions and stored return of each.

    A cell resumed from another machine's run of ``experiments/fig56_sources.sh`` transferred from
    other sources (SAC repeats exactly on one machine, not always across machines), so a cell
    is reused only when the fingerprint it recorded is this knowledge base's.
    """
    return sorted(
        f"{e.meta['task']['env_id']}/{e.meta['task']['reward']} n={e.meta['n_transitions']} "
        f"return={float(e.meta.get('final_return') or 0.0):.3f}"
        for e in entries
    )


def cached_cell(
    path: Path, method: str, fingerprint: list[str], budget: dict[str, Any], seeds: list[int]
) -> dict[str, Any] | None:
    """The cell at ``path`` when it can be reused (``None``: run it).

    It must have run with the same budget and seeds; ``sac`` and ``sac-fbo`` read no source,
    the others must have run against the same ones.
    """
    if not path.exists():
        return None
    cell: dict[str, Any] = json.loads(path.read_text())
    if cell.get("budget") != budget or cell.get("seeds", seeds) != seeds:
        reason = "another budget or other seeds"
    elif method not in SOURCE_FREE and cell.get("kb") != fingerprint:
        reason = "other sources"
    else:
        return cell
    print(f"progress: {path} ran with {reason}; running it again", file=sys.stderr)
    return None


def summarise(
    cells: dict[str, dict[str, Any]], transfer_period: tuple[int, int] | None = None
) -> dict[str, Any]:
    """Mean ± std per method and Table 5.1's significant top periods.

    With ``transfer_period`` (its first and last step), also the returns of the training
    episodes each method ran wholly inside it (:func:`period_returns_over_seeds`), for cells
    that recorded their episodes.
    """
    steps = next(iter(cells.values()))["steps"]
    curves = {m: np.asarray(c["curves"]) for m, c in cells.items()}
    periods = dominance_periods(steps, curves) if len(curves) > 1 else []
    return {
        "steps": steps,
        "mean": {m: c.mean(axis=0).tolist() for m, c in curves.items()},
        "std": {m: c.std(axis=0, ddof=1).tolist() for m, c in curves.items()},
        "significant_periods": [vars(p) for p in periods],
        "chosen": {m: c["chosen"] for m, c in cells.items()},
        "scores": {m: scores(steps, c, curves.get("sac")) for m, c in curves.items()},
        "transfer_period_returns": {
            m: period_returns_over_seeds(c["episodes"], *transfer_period)
            for m, c in cells.items()
            if transfer_period is not None and "episodes" in c
        },
    }


def scores(steps: list[int], curves: np.ndarray, sac: np.ndarray | None) -> dict[str, float | None]:
    """Area under the curve and final return, mean and std over seeds.

    Against SAC (``sac``, the same seeds): Eq. 6.1 of the mean areas and Welch's two-sided p
    of the per-seed areas.
    """
    areas = np.array([total_reward(steps, row) for row in curves])
    finals = curves[:, -1]
    result: dict[str, float | None] = {
        "area_mean": float(areas.mean()), "area_std": float(areas.std(ddof=1)),
        "final_mean": float(finals.mean()), "final_std": float(finals.std(ddof=1)),
        "eq61_vs_sac": None, "p_area_vs_sac": None,
    }  # fmt: skip
    if sac is not None and sac is not curves:
        sac_areas = np.array([total_reward(steps, row) for row in sac])
        span = max(float(steps[-1]) - float(steps[0]), 1.0)  # the scale of Eq. 6.1's rule
        height = float(np.abs(np.concatenate([curves, sac])).max())
        result["eq61_vs_sac"] = total_reward_ratio(
            float(areas.mean()), float(sac_areas.mean()), span * max(height, 1e-12)
        )
        result["p_area_vs_sac"] = float(stats.ttest_ind(areas, sac_areas, equal_var=False).pvalue)
    return result


def random_policy_return(task: TaskSpec, seeds: list[int], episodes: int) -> list[float]:
    """A uniform-random policy's return on the seeds' evaluation episodes (mean, std).

    The trivial reference beside the table.
    """
    space = make_env(task).action_space
    space.seed(0)
    returns = [evaluation_returns(lambda _: space.sample(), task, s, 0, episodes) for s in seeds]
    return [float(np.mean(returns)), float(np.std(returns, ddof=1))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kb", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--targets", default=",".join(TARGETS))
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--budget", default="cpu", help="a profile name or a JSON object")
    parser.add_argument(
        "--summary-only", action="store_true", help="summarise the cells there are, run none"
    )
    parser.add_argument("--markdown", action="store_true", help="print the table on stderr too")
    parser.add_argument(
        "--pairs",
        type=Path,
        default=Path("runs/table51_pairs"),
        help="where aligned pairs are kept for LSS and resumed cells (about 0.5 MB each)",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    process_run = run_metadata(kind="experiments.table51")  # the code as it is when the run starts
    seeds = [int(s) for s in args.seeds.split(",")]
    profile = json.loads(args.budget) if args.budget.lstrip().startswith("{") else args.budget
    entries = KnowledgeBase(args.kb).entries("continuous")
    fingerprint = kb_fingerprint(entries)
    report: dict[str, Any] = {"kb": str(args.kb), "sources": fingerprint, "seeds": seeds,
                              "targets": {}}  # fmt: skip
    for name in args.targets.split(","):
        task = TARGETS[name]
        budget = budget_for(profile, task_family(task))
        budget_record = json.loads(json.dumps(budget.to_dict()))  # as a cell file holds it
        cells: dict[str, dict[str, Any]] = {}
        shared = SharedAlignments(directory=args.pairs / name)  # MSS, LSS and reruns
        for method in args.methods.split(","):
            path = args.out / name / f"{method}.json"
            cell = cached_cell(path, method, fingerprint, budget_record, seeds)
            if cell is None and args.summary_only:
                continue
            if cell is None:
                print(f"progress: {name} {method} ({len(seeds)} seeds)", file=sys.stderr)
                path.parent.mkdir(parents=True, exist_ok=True)
                cell = {"budget": budget_record, "kb": fingerprint, "seeds": seeds,
                        **run_cell(task, method, entries, budget, seeds, f"{name} {method}",
                                   shared),
                        "run": {**process_run, "target": name, "method": method,
                                "finished_at": datetime.now(UTC).isoformat()}}  # fmt: skip
                path.write_text(json.dumps(cell))
            cells[method] = cell
        if not cells:
            continue
        periods_end = (budget.sampling_steps, budget.sampling_steps + budget.transfer_steps)
        summary = summarise(cells, periods_end)
        summary["random_policy_return"] = random_policy_return(task, seeds, budget.eval_episodes)
        summary["periods_end"] = list(periods_end)
        report["targets"][name] = summary
    report["run"] = process_run
    args.out.mkdir(parents=True, exist_ok=True)
    figure(report, args.out / "figs57_58.png")
    (args.out / "table51.json").write_text(json.dumps(report, indent=2))
    print(json.dumps(report, indent=2))
    if args.markdown:
        print(markdown(report), file=sys.stderr)


if __name__ == "__main__":
    main()
