"""``sequence``: the lifelong loop of Chapter 6, driven by this worker.

The job runs ``workers.core.lifelong.run_lifelong``, the loop ``simknot lifelong`` runs
offline, over the service's ports (``workers.jobs.service_ports``). A redelivered job resumes
after the last step that ended: each step's entry is stored under a key of its own, so the
knowledge base never gets it twice.
"""

from __future__ import annotations

from typing import Any

from contract.specs import SequenceSpec
from workers.core.lifelong import LifelongSettings, StepPorts, run_lifelong
from workers.core.metrics import sequence_score
from workers.jobs.baselines import ServiceBaselines
from workers.jobs.runner import JobRun
from workers.jobs.service_ports import ServiceEntries, ServiceSink
from workers.jobs.specs import lifelong_task


def settings_of(spec: SequenceSpec) -> LifelongSettings:
    """The core's settings of a ``sequence`` job's spec."""
    return LifelongSettings(
        method=spec.method,
        budget=spec.budget,
        seeds=tuple(spec.seeds),
        baseline=spec.baseline,
        guard=spec.guard,
        discrete_similarity=spec.discrete_similarity,
        concurrent_baseline=spec.concurrent_baseline,
        reuse_baselines=spec.reuse_baselines,
    )


def sequence_job(run: JobRun) -> dict[str, Any]:
    """Run every unfinished step in order."""
    spec = run.spec_as(SequenceSpec)
    prefix = f"sequence-{spec.sequence_id}"
    entries = ServiceEntries(run, spec.knowledge_base_id, prefix, spec.tasks)
    sink = ServiceSink(run, spec, entries, run.client.sequence(spec.sequence_id)["steps"])
    baselines = ServiceBaselines(run, spec.sequence_id, sink.run_ids)
    results = run_lifelong(
        [lifelong_task(t) for t in spec.tasks],
        settings_of(spec),
        StepPorts(entries, entries, sink, run.should_stop, baselines),
    )
    run.check()
    score, undefined = sequence_score(
        r.metrics["total_reward_ratio"] for r in results if "total_reward_ratio" in r.metrics
    )
    return {
        "steps": len(spec.tasks),
        "entry_ids": [sink.entry_ids[p] for p in sorted(sink.entry_ids)],
        "total_reward_ratio_sum": score,  # over the steps this delivery ran
        "undefined_ratios": undefined,
    }
