"""Markdown for Tables 4.2-4.4, next to the seed's own numbers."""

from __future__ import annotations

from collections.abc import Mapping

from workers.core.value_tables import ValueTables

NAMES = ("FL", "F8", "TA", "AC", "MC", "PE")

# The seed's Table 4.2 (upper triangles; the matrices are symmetric).
SEED_STATE_SCORES = {
    "FL": (0.49, 0.46, 0.48, 0.13, 0.35, 0.24),
    "F8": (None, 0.51, 0.48, 0.13, 0.42, 0.25),
    "TA": (None, None, 0.51, 0.16, 0.40, 0.27),
    "AC": (None, None, None, 0.81, 0.37, 0.56),
    "MC": (None, None, None, None, 0.46, 0.38),
    "PE": (None, None, None, None, None, 0.45),
}
SEED_ACTION_SCORES = {
    "FL": (0.78, 0.76, 0.62, 0.58, 0.79, 0.76),
    "F8": (None, 0.85, 0.64, 0.50, 0.80, 0.71),
    "TA": (None, None, 0.62, 0.50, 0.62, 0.57),
    "AC": (None, None, None, 0.98, 0.61, 0.77),
    "MC": (None, None, None, None, 0.89, 0.80),
    "PE": (None, None, None, None, None, 0.88),
}
# Table 4.3: sources ranked per target.
SEED_RANKINGS = {
    "FL": ("FL TA F8 MC PE AC", "MC FL F8 PE TA AC"),
    "F8": ("F8 TA FL MC PE AC", "F8 MC FL PE TA AC"),
    "TA": ("TA F8 FL MC PE AC", "F8 MC TA FL PE AC"),
    "AC": ("AC PE MC TA FL F8", "AC PE MC FL F8 TA"),
    "MC": ("MC F8 TA PE AC FL", "MC F8 PE FL TA AC"),
    "PE": ("AC PE MC TA F8 FL", "PE MC AC FL F8 TA"),
}
# Table 4.4: transfer ratio, rows = target, columns = source (diagonal omitted).
SEED_TRANSFER_RATIOS = {
    "FL": (None, 1.67, 0.35, 0.001, 0, 0),
    "F8": (1.27, None, 0.05, 0.0002, 0.0006, 0),
    "TA": (0.99, 0.99, None, 1.01, 1.01, -23.96),
    "AC": (1.15, 1.16, 1.17, None, 1.17, 1.18),
    "MC": (1.08, 1.08, 1.08, 1.08, None, 1.08),
    "PE": (1.32, 1.31, 1.32, 1.31, 1.31, None),
}


def _cell(value: float | None, digits: int = 2) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _score_table(
    title: str,
    ours: Mapping[str, Mapping[str, float]],
    seed: Mapping[str, tuple[float | None, ...]],
    names: list[str],
) -> list[str]:
    lines = [
        f"#### {title}: ours (target row vs source column) / the seed's",
        "",
        "| target \\ source | " + " | ".join(names) + " |",
        "|" + " --- |" * (len(names) + 1),
    ]
    for target in names:
        row = ours[target]
        best = max(row.values())
        cells = []
        for source in names:
            mark = "**" if row[source] == best else ""
            theirs = _seed_symmetric(seed, target, source)
            cells.append(f"{mark}{row[source]:.2f}{mark} / {_cell(theirs)}")
        lines.append(f"| {target} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _relative(eq_6_1: float | None) -> str:
    """``1 + r`` of an Eq. 6.1 ratio (``n/a`` when undefined)."""
    return "n/a" if eq_6_1 is None else f"{1.0 + eq_6_1:.2f}"


def _seed_symmetric(seed: Mapping[str, tuple[float | None, ...]], a: str, b: str) -> float | None:
    if a not in seed or b not in seed:
        return None
    i, j = NAMES.index(a), NAMES.index(b)
    return seed[NAMES[min(i, j)]][max(i, j)]


def render_value_tables(tables: ValueTables) -> str:
    """Tables 4.2-4.4 of ``tables`` as Markdown, the seed's values beside ours."""
    names = tables.names
    lines = [
        "### Table 4.2: similarity scores (bold: the row's largest)",
        "",
        *_score_table("Ī^S", tables.state_scores, SEED_STATE_SCORES, names),
        *_score_table("Ī^A", tables.action_scores, SEED_ACTION_SCORES, names),
        "### Table 4.3: source rankings (most similar first)",
        "",
        "| target | ours, Ī^S | seed, Ī^S | ours, Ī^A | seed, Ī^A | twin's rank (Ī^S, Ī^A) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for target in names:
        state, action = tables.ranking(target, "state"), tables.ranking(target, "action")
        seed_state, seed_action = SEED_RANKINGS.get(target, ("", ""))
        rank = f"{state.index(target) + 1}, {action.index(target) + 1}"
        lines.append(
            f"| {target} | {' '.join(state)} | {seed_state} | {' '.join(action)} | "
            f"{seed_action} | {rank} |"
        )
    lines += [
        "",
        "### Table 4.4: transfer over scratch, 1 + Eq. 6.1 = 1 + (TR - TR_scratch) / "
        "|TR_scratch| (ours / the seed's)",
        "",
        "Above 1 is better than learning from scratch. For a task with positive returns this "
        "is TR_transfer / TR_scratch, Section 2.4's transfer ratio; with negative returns the "
        "plain ratio of areas inverts (tables.json keeps it as `transfer_ratio`). The last "
        "column is the control: a zero table with the transfer schedules.",
        "",
        "| target \\ source | " + " | ".join(names) + " | control |",
        "|" + " --- |" * (len(names) + 2),
    ]
    for target in names:
        cells = []
        for source in names:
            if source == target:
                cells.append("—")
                continue
            theirs = SEED_TRANSFER_RATIOS.get(target, ())
            seed_value = theirs[NAMES.index(source)] if source in NAMES and theirs else None
            digits = 4 if seed_value and abs(seed_value) < 0.01 else 2
            cells.append(
                f"{_relative(tables.eq_6_1(target, source))} / {_cell(seed_value, digits)}"
            )
        control = tables.control_reports.get(target, {}).get("total_reward_ratio")
        cells.append(_relative(control))
        lines.append(f"| {target} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
