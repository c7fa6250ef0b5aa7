"""Table 5.1 as Markdown: each method's significant top periods per target, beside the seed's.

A cell reads ``score / start, end``: the method's mean return (over seeds, smoothed) averaged
over an uninterrupted period in which it was on top and significantly better than every other
method, and the period's first and last evaluation step in thousands. ``—``: never
significantly on top. Bold: the target's period of highest score (the seed's rule).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from workers.core.metrics import smooth

METHOD_NAMES = {
    "sac": "SAC",
    "sac-fbo": "SAC+FBO",
    "apgt": "APGT",
    "simknot-lss": "SimKnoT LSS",
    "simknot": "SimKnoT MSS",
}
"""Our method names and the seed's."""

METHOD_COLOURS = {
    "sac": "tab:blue",
    "sac-fbo": "tab:orange",
    "apgt": "tab:green",
    "simknot-lss": "tab:purple",
    "simknot": "tab:red",
}
"""One colour per method in every panel."""

TARGET_NAMES = {
    "halfcheetah": "H. Cheetah",
    "hopper": "Hopper",
    "ip-dense": "IP",
    "swimmer": "Swimmer",
    "walker2d": "Walker2D",
    "idp": "IDP",
}
"""Fig. 5.6's labels and the seed's column names, in the seed's column order."""

SEED_TABLE_51: dict[str, dict[str, tuple[float, int, int]]] = {
    "sac": {"idp": (9351.5, 780, 781)},
    "sac-fbo": {
        "halfcheetah": (35.2, 90, 91),
        "hopper": (182.9, 45, 46),
        "ip-dense": (373.6, 16, 21),
        "walker2d": (235.2, 50, 53),
        "idp": (90.2, 10, 21),
    },
    "apgt": {"hopper": (229.3, 60, 63)},
    "simknot-lss": {"halfcheetah": (-234.8, 1, 2)},
    "simknot": {
        "halfcheetah": (6531.8, 948, 949),
        "hopper": (2014.9, 944, 945),
        "ip-dense": (9998.6, 302, 303),
        "walker2d": (1194.3, 933, 937),
        "idp": (9357.1, 229, 230),
    },
}
"""The seed's Table 5.1 (1M steps per target): method → target → (score, start, end × 10³)."""


def _spread(mean: float, std: float) -> str:
    """``mean ± std`` of returns, in whole units from a mean of 100 up, else one decimal."""
    digits = 0 if abs(mean) >= 100 else 1
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _period(score: float, start: float, end: float, bold: bool) -> str:
    text = f"{score:.1f} / {start:g}, {end:g}"
    return f"**{text}**" if bold else text


def _seed_rows(targets: list[str]) -> list[str]:
    best = {
        t: max((row[t][0], m) for m, row in SEED_TABLE_51.items() if t in row)[1]
        for t in targets
        if any(t in row for row in SEED_TABLE_51.values())
    }
    rows = []
    for method, name in METHOD_NAMES.items():
        cells = []
        for target in targets:
            entry = SEED_TABLE_51[method].get(target)
            cells.append("—" if entry is None else _period(*entry, bold=best.get(target) == method))
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return rows


def _our_rows(report: dict[str, Any], targets: list[str]) -> list[str]:
    periods = {t: report["targets"][t]["significant_periods"] for t in targets}
    best = {t: max(ps, key=lambda p: p["mean_return"])["method"] if ps else None
            for t, ps in periods.items()}  # fmt: skip
    rows = []
    for method, name in METHOD_NAMES.items():
        cells = []
        for target in targets:
            summary = report["targets"][target]
            if method not in summary["mean"]:
                cells.append("not run")
                continue
            if len(summary["mean"]) < 2:
                cells.append("no other method run")
                continue
            own = [p for p in periods[target] if p["method"] == method]
            top = max(own, key=lambda p: p["mean_return"], default=None)
            cells.append(
                "—"
                if top is None
                else _period(
                    top["mean_return"],
                    top["start_step"] / 1000,
                    top["end_step"] / 1000,
                    bold=best[target] == method,
                )
                + (f" (+{len(own) - 1} more)" if len(own) > 1 else "")
            )
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return rows


def _score_rows(report: dict[str, Any], targets: list[str]) -> list[str]:
    rows = []
    for method, name in METHOD_NAMES.items():
        cells = []
        for target in targets:
            score = report["targets"][target].get("scores", {}).get(method)
            if score is None:
                cells.append("not run")
                continue
            text = (
                f"{score['area_mean'] / 1e6:.1f} ± {score['area_std'] / 1e6:.1f} "
                f"({_spread(score['final_mean'], score['final_std'])})"
            )
            if score["eq61_vs_sac"] is not None:
                text += f"; {score['eq61_vs_sac']:+.2f}, p {score['p_area_vs_sac']:.2f}"
            cells.append(text)
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    randoms = [report["targets"][t].get("random_policy_return") for t in targets]
    cells = ["" if r is None else f"({_spread(r[0], r[1])})" for r in randoms]
    rows.append("| a uniform-random policy | " + " | ".join(cells) + " |")
    return rows


def _transfer_period_rows(report: dict[str, Any], targets: list[str]) -> list[str]:
    rows = []
    for method, name in METHOD_NAMES.items():
        found = [
            report["targets"][t].get("transfer_period_returns", {}).get(method) for t in targets
        ]
        if all(f is None for f in found):
            continue
        cells = []
        for f in found:
            if f is None or f["mean"] is None:
                cells.append("not recorded" if f is None else "no whole episode")
                continue
            std = 0.0 if f["std"] is None else f["std"]
            cells.append(f"{_spread(f['mean'], std)} ({sum(f['episodes'])} episodes)")
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return rows


def markdown(report: dict[str, Any]) -> str:
    """Our table (the periods of highest score per method) and the seed's, same layout."""
    targets = [t for t in TARGET_NAMES if t in report["targets"]]
    if not targets:
        return "No cell has run yet."
    header = "| method | " + " | ".join(TARGET_NAMES[t] for t in targets) + " |"
    rule = "| --- " * (len(targets) + 1) + "|"
    return "\n".join(
        [
            "Ours (score / start, end × 10³ steps):",
            "",
            header,
            rule,
            *_our_rows(report, targets),
            "",
            "The seed's (1M steps per target):",
            "",
            header,
            rule,
            *_seed_rows(targets),
            "",
            "Area under the curve × 10⁶ (final return), mean ± std over seeds; "
            "Eq. 6.1 against SAC and Welch's p of the areas:",
            "",
            header,
            rule,
            *_score_rows(report, targets),
            *_transfer_period_section(report, targets, header, rule),
        ]
    )


def _transfer_period_section(
    report: dict[str, Any], targets: list[str], header: str, rule: str
) -> list[str]:
    rows = _transfer_period_rows(report, targets)
    if not rows:
        return []
    return [
        "",
        "Return of the training episodes run wholly inside the transfer period (SimKnoT: the "
        "transferred policy acting), mean ± std over seeds of each seed's mean:",
        "",
        header,
        rule,
        *rows,
    ]


def _most_chosen(chosen: list[str | None]) -> str:
    named = [c.split("/")[0].removesuffix("-v5") for c in chosen if c is not None]
    return Counter(named).most_common(1)[0][0] if named else "none"


def figure(report: dict[str, Any], path: Path) -> None:
    """Figs. 5.7–5.8: each target's mean ± std curves of every method run, in one grid.

    As the seed's: the mean over seeds smoothed with the centred window of 15 points (the std
    band smoothed alike). Dotted line: the end of the sampling period; dashed: the end of the
    transfer period. Grey line: a uniform-random policy. The title names the sources SimKnoT
    MSS and LSS chose most often (over seeds).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    targets = [t for t in TARGET_NAMES if t in report["targets"]]
    if not targets:
        return
    columns = min(3, len(targets))
    rows = -(-len(targets) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(5 * columns, 3.6 * rows), squeeze=False)
    for ax, target in zip(axes.flat, targets, strict=False):
        summary = report["targets"][target]
        steps = np.asarray(summary["steps"]) / 1000
        for method, mean in summary["mean"].items():
            mean, std = smooth(mean), smooth(summary["std"][method])
            colour = METHOD_COLOURS.get(method)
            ax.plot(steps, mean, color=colour, label=METHOD_NAMES.get(method, method))
            ax.fill_between(steps, mean - std, mean + std, color=colour, alpha=0.15)
        for end, style in zip(summary.get("periods_end", []), (":", "--"), strict=False):
            ax.axvline(end / 1000, color="black", linestyle=style, linewidth=0.8)
        if summary.get("random_policy_return") is not None:
            ax.axhline(summary["random_policy_return"][0], color="grey", linewidth=0.8)
        chosen = summary.get("chosen", {})
        picks = [f"{label} {_most_chosen(chosen[m])}" for m, label in
                 (("simknot", "MSS"), ("simknot-lss", "LSS")) if m in chosen]  # fmt: skip
        title = TARGET_NAMES[target] + (f" ({', '.join(picks)})" if picks else "")
        ax.set(title=title, xlabel="env steps × 10³", ylabel="evaluation return")
    for ax in list(axes.flat)[len(targets) :]:
        ax.axis("off")
    handles = {}  # every method drawn anywhere, once: one legend for the grid
    for ax in axes.flat:
        handles.update(zip(*reversed(ax.get_legend_handles_labels()), strict=True))
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=len(handles))
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(path, dpi=100)
    plt.close(fig)
