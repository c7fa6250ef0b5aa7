"""Writing a finished sequence as ``summary.json``, ``report.md`` and PNG figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from workers.core.lifelong import StepResult, sequence_summary
from workers.reports.figures import ratio_bars, similarity_heatmap, step_learning_curves


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def write_summary(
    results: list[StepResult], out: Path, header: dict[str, Any], complete: bool
) -> dict[str, Any]:
    """Write ``summary.json`` for the steps in ``results``; the summary.

    ``complete``: whether the sequence ended (``False``: the steps finished so far, written
    after each one, so a run stopped or killed later keeps them). Written to a temporary
    name and renamed: a reader never sees half a file.
    """
    summary = {**header, **sequence_summary(results), "complete": complete}
    partial = out / "summary.json.partial"
    partial.write_text(json.dumps(summary, indent=2))
    partial.replace(out / "summary.json")
    return summary


def write_report(
    results: list[StepResult], out: Path, method: str, header: dict[str, Any]
) -> dict[str, Any]:
    """Write everything into ``out``; the summary."""
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    summary = write_summary(results, out, header, complete=True)
    names = {r.entry_id: f"{r.position}: {r.task.name}" for r in results if r.entry_id}
    columns = [r.entry_id for r in results[:-1] if r.entry_id]
    values = [[r.similarity.get(c) for c in columns] for r in results]
    similarity_heatmap(
        [f"{r.position}: {r.task.name}" for r in results],
        [names[c] for c in columns],
        values,
        figures / "similarity.png",
        f"{header.get('name', 'sequence')}: similarity",
    )
    for r in results:
        path = figures / f"curves-{r.position}.png"
        step_learning_curves(r, method, path, f"{r.position}: {r.task.name}")
    ratio_bars(
        [f"{r.position}: {r.task.name}" for r in results],
        [r.metrics.get("total_reward_ratio") for r in results],
        figures / "ratios.png",
    )
    (out / "report.md").write_text(_markdown(results, summary, method))
    return summary


def _markdown(results: list[StepResult], summary: dict[str, Any], method: str) -> str:
    lines = [
        f"# {summary.get('name', 'sequence')}: {method}",
        "",
        f"Budget `{json.dumps(summary.get('budget'))}`, seeds {summary.get('seeds')}. "
        f"Sum of Eq. 6.1 ratios: **{summary['total_reward_ratio_sum']:.3f}** "
        f"({summary['undefined_ratios']} undefined). Guard against negative transfer: fired "
        f"{summary['guard_fired']} of {summary['guard_asked']} times.",
        "",
        "| step | task | source | similarity | TR transfer | TR scratch | Eq. 6.1 | "
        "jumpstart | asymptote | forgetting (now / stored) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    names = {r.entry_id: f"{r.position}: {r.task.name}" for r in results}
    for r in results:
        m = r.metrics
        similarity = ", ".join(f"{names.get(k, k)} {v:.3g}" for k, v in r.similarity.items())
        forgetting = "; ".join(
            f"{names.get(f.entry_id, f.entry_id)} {f.current_return:.3g} / {_fmt(f.stored_return)}"
            for f in r.forgetting
        )
        lines.append(
            f"| {r.position} | {r.task.name} | {names.get(r.chosen, '—') if r.chosen else '—'} "
            f"| {similarity or '—'} | {_fmt(m.get('total_reward'))} "
            f"| {_fmt(m.get('scratch_total_reward'))} | {_fmt(m.get('total_reward_ratio'))} "
            f"| {_fmt(m.get('jumpstart'))} | {_fmt(m.get('asymptotic_return'))} | {forgetting} |"
        )
    lines += ["", "![similarity](figures/similarity.png)", "", "![Eq. 6.1](figures/ratios.png)", ""]
    for r in results:
        final = float(np.mean(r.curves[:, -1])) if r.curves.size else float("nan")
        unit = "episode" if r.kind == "discrete" else "step"
        lines += [
            f"## {r.position}: {r.task.name}",
            "",
            f"Final mean return {final:.4g}; phases ({unit}s): "
            + ", ".join(f"{p['name']} [{p[f'start_{unit}']}, {p[f'end_{unit}']})" for p in r.phases)
            + ".",
        ]
        baseline = r.metrics.get("baseline")
        if baseline is not None:
            lines.append(_baseline_line(baseline))
        if r.metrics.get("transfer_mode") and r.similarity:  # a step that had sources
            lines.append(_transfer_slot_line(r.metrics, names))
        check = r.metrics.get("skill_check")
        if check is not None:
            lines.append(_skill_line(check))
        periods = r.metrics.get("significant_periods")
        if periods is not None:
            lines.append(
                "Significant top periods (Table 5.1): "
                + (
                    ", ".join(
                        f"{p['method']} {p['start_step']:.0f}–{p['end_step']:.0f}" for p in periods
                    )
                    or "none"
                )
                + "."
            )
        lines += ["", f"![curves](figures/curves-{r.position}.png)", ""]
    return "\n".join(lines)


BASELINE_SOURCES = {
    "reused": "reused (trained before with the same task, seeds, budget and code version",
    "transfer-run": "the transfer run itself (no entry to transfer from: SAC on the same seeds)",
    "concurrent": "trained beside the transfer run, in a second process",
    "trained": "trained after the transfer run",
}


def _baseline_line(baseline: dict[str, Any]) -> str:
    """Where a step's scratch baseline came from (``metrics.baseline``)."""
    text = BASELINE_SOURCES.get(baseline["source"], baseline["source"])
    if baseline["source"] == "reused":
        origin = baseline.get("origin") or {}
        text += f": step {origin.get('position', '?')}, {origin.get('task', '?')})"
    elif baseline.get("seconds"):
        text += f", {baseline['seconds']:.0f} s"
    return f"Scratch baseline: {text}."


def _transfer_slot_line(metrics: dict[str, Any], names: dict[str | None, str]) -> str:
    """The step's transfer mode and what its judge saw (``transfer_mode``, ``judge``)."""
    text = f"Transfer mode `{metrics['transfer_mode']}`"
    verdicts = metrics.get("judge")
    if not verdicts:
        return text + " (unjudged)."
    seeds = []
    for seed, verdict in enumerate(verdicts):
        tried = ", ".join(
            f"{names.get(c['entry_id'], c['entry_id'])} via {c['mapping']} "
            f"(score {c['score']:.3g}, return {c['episode_return']:.4g})"
            for c in verdict["candidates"]
        )
        kept = "refused all" if verdict["refused"] else f"kept #{verdict['chosen'] + 1}"
        seeds.append(f"seed {seed}: own policy {verdict['own_return']:.4g}; {tried}; {kept}")
    return text + "; the judge: " + "; ".join(seeds) + "."


def _skill_line(check: dict[str, Any]) -> str:
    """The transferred policy against trivial ones in the transfer period (``skill_check``)."""
    means = ", ".join("—" if m is None else f"{m:.4g}" for m in check["mean_returns"])
    references = ", ".join(
        f"{name} {r['mean']:.4g} ± {r['std']:.2g}" for name, r in check["references"].items()
    )
    text = (
        f"Transferred policy in the transfer period: mean episode return {means} per seed; "
        f"trivial policies {references}; {check['seeds_beating_trivial']} of "
        f"{check['seeds_measured']} measured seeds beat both"
    )
    return text + (" (**no skill carried**)." if check["warning"] else ".")
