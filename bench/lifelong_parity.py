"""One sequence, offline and over HTTP: do ``simknot lifelong`` and the ``sequence`` job agree?

Runs a sequence file twice on the same seeds: offline (``simknot lifelong``, a folder as the
knowledge base) and through the embedded service (``simknot serve`` + ``simknot submit``, SQLite,
one worker). Prints, as JSON, each step's numbers from both: the chosen source (as the position
of the step whose entry it is), the similarity row (by the same positions), Eq. 6.1 and the
other SPEC §2 metrics, the final evaluation return of every seed, and the forgetting changes;
then ``agree``: every number equal up to ``--tolerance``. ``--save`` keeps the JSON, so a run
before a refactor can be compared with one after (``--compare OLD.json``).

``python bench/lifelong_parity.py --sequence examples/lifelong-smoke.yaml --seeds 0,1``
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simknot.local import SIMKNOT, LocalSystem  # noqa: E402

COMPARED_METRICS = (
    "total_reward_ratio",
    "jumpstart",
    "asymptotic_performance",
    "time_to_threshold",
    "total_reward",
)


def positions_of(entry_ids: list[Any]) -> dict[str, int]:
    """Entry id (as text) → the position of the step that stored it."""
    return {str(entry): position for position, entry in enumerate(entry_ids)}


def step_numbers(
    step: dict[str, Any], where: dict[str, int], finals: list[float]
) -> dict[str, Any]:
    """The comparable numbers of one step, entries named by the position that stored them."""
    metrics = step.get("metrics") or {}
    chosen = step.get("chosen")
    return {
        "chosen_position": None if chosen is None else where.get(str(chosen)),
        "similarity": {
            str(where[key]): value
            for key, value in sorted(step["similarity"].items())
            if key in where
        },
        "metrics": {k: metrics.get(k) for k in COMPARED_METRICS if k in metrics},
        "final_returns": finals,
        "forgetting": [
            round(f["change"], 12) for f in metrics.get("forgetting", step.get("forgetting", []))
        ],
    }


def offline(sequence: Path, seeds: str, work: Path) -> list[dict[str, Any]]:
    """``simknot lifelong``'s steps."""
    out = work / "offline"
    subprocess.run(
        [*SIMKNOT, "lifelong", "--sequence", str(sequence), "--seeds", seeds, "--out", str(out)],
        cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    steps = summary["steps"]
    where = positions_of([s["entry_id"] for s in steps])
    numbers = []
    for step in steps:
        finals = [runs[-1] for runs in step["curve"]["mean_returns_per_seed"]]
        row = {"chosen": step["chosen_entry"], "similarity": step["similarity"],
               "metrics": step["metrics"], "forgetting": step["forgetting"]}  # fmt: skip
        numbers.append(step_numbers(row, where, finals))
    return numbers


def get(url: str, token: str) -> Any:
    """One authenticated GET."""
    request = urllib.request.Request(url, headers={"Authorization": f"Bearer {token}"})
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read())


def final_returns(url: str, token: str, run_ids: list[int]) -> list[float]:
    """Each run's last ``episode_return``."""
    finals = []
    for run_id in run_ids:
        page = get(f"{url}/api/v1/runs/{run_id}/metrics?key=episode_return&max_points=10000", token)
        points = page["points"] if isinstance(page, dict) else page
        finals.append(float(points[-1]["value"]))
    return finals


def over_http(sequence: Path, seeds: str, work: Path) -> list[dict[str, Any]]:
    """The ``sequence`` job's steps, on the embedded default."""
    data = work / "serve"
    with LocalSystem(data) as system:
        system.start_serve()
        url = system.url
        document = yaml.safe_load(sequence.read_text())
        document["seeds"] = [int(seed) for seed in seeds.split(",")]
        patched = work / sequence.name
        patched.write_text(yaml.safe_dump(document))
        done = subprocess.run(
            [*SIMKNOT, "submit", str(patched), "--data-dir", str(data), "--api-url", url],
            cwd=ROOT, capture_output=True, text=True, check=False,
        )  # fmt: skip
        if done.returncode != 0:
            raise SystemExit(f"simknot submit failed: {done.stderr.strip()[-2000:]}")
        summary = json.loads(done.stdout.strip().splitlines()[-1])
        token = (data / "api-token").read_text().strip()
        steps = get(f"{url}/api/v1/sequences/{summary['id']}", token)["steps"]
        where = positions_of([s["entry_id"] for s in steps])
        numbers = []
        for step in steps:
            metrics = step["metrics"]
            finals = final_returns(url, token, metrics["transfer_run_ids"])
            row = {"chosen": step.get("source_entry_id"), "similarity": step["similarity"] or {},
                   "metrics": metrics}  # fmt: skip
            numbers.append(step_numbers(row, where, finals))
        return numbers


def differences(a: Any, b: Any, tolerance: float, path: str = "") -> list[str]:
    """Where two JSON values differ (numbers: by more than ``tolerance``)."""
    if isinstance(a, dict) and isinstance(b, dict):
        found = [f"{path}.{k}: only one side" for k in sorted(set(a) ^ set(b))]
        for key in sorted(set(a) & set(b)):
            found += differences(a[key], b[key], tolerance, f"{path}.{key}")
        return found
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} vs {len(b)} items"]
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in differences(x, y, tolerance, f"{path}[{i}]")
        ]
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        same = math.isclose(a, b, rel_tol=tolerance, abs_tol=tolerance)
        return [] if same else [f"{path}: {a} vs {b}"]
    return [] if a == b else [f"{path}: {a!r} vs {b!r}"]


def main() -> int:
    """Run both and print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sequence", type=Path, default=ROOT / "examples" / "lifelong-smoke.yaml")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--tolerance", type=float, default=1e-9)
    parser.add_argument("--save", type=Path, default=None, help="also write the JSON here")
    parser.add_argument("--compare", type=Path, default=None, help="an earlier --save to diff")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="simknot-parity-"))
    try:
        started = time.monotonic()
        off = offline(args.sequence, args.seeds, work)
        offline_s = time.monotonic() - started
        http = over_http(args.sequence, args.seeds, work)
        report: dict[str, Any] = {
            "sequence": str(args.sequence.relative_to(ROOT))
            if args.sequence.is_relative_to(ROOT)
            else str(args.sequence),
            "seeds": args.seeds,
            "offline": off,
            "http": http,
            "offline_vs_http": differences(off, http, args.tolerance),
            "wall_s": {
                "offline": round(offline_s, 1),
                "total": round(time.monotonic() - started, 1),
            },
        }
        if args.compare is not None:
            earlier = json.loads(args.compare.read_text())
            report["vs_earlier"] = {
                side: differences(earlier[side], report[side], args.tolerance)
                for side in ("offline", "http")
            }
        report["agree"] = not report["offline_vs_http"] and not any(
            report.get("vs_earlier", {}).values()
        )
        text = json.dumps(report, indent=2)
        if args.save is not None:
            args.save.write_text(text + "\n")
        print(text)
        return 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
