"""``make demo``: the main job on the embedded default, end to end.

Starts ``simknot serve`` (API + one worker, SQLite database and broker, local artifacts) on a
temporary data dir, submits ``examples/lifelong-smoke.yaml``, follows it with a progress bar,
prints the similarity matrix and the transfer results, writes the heatmap PNG to
``runs/demo/similarity.png``, and stops the server.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simknot.local import SIMKNOT, LocalSystem, ProcessError  # noqa: E402


def main() -> int:
    """Run the demo; 0 if the sequence succeeded."""
    system = LocalSystem(Path(tempfile.mkdtemp(prefix="simknot-demo-")))
    out = ROOT / "runs" / "demo"
    out.mkdir(parents=True, exist_ok=True)
    print(f"demo: starting simknot serve on {system.url} (data in {system.data_dir})", flush=True)
    started = time.monotonic()
    try:
        try:
            system.start_serve()
        except ProcessError as error:
            raise SystemExit(f"simknot serve did not start: {error}") from None
        connection = ["--data-dir", str(system.data_dir), "--api-url", system.url]
        submitted = subprocess.run(
            [*SIMKNOT, "submit", str(ROOT / "examples" / "lifelong-smoke.yaml"), *connection],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            text=True,
            check=False,
        )
        lines = submitted.stdout.strip().splitlines()
        print("\n".join(lines[:-1]))
        if not lines:
            raise SystemExit("simknot submit printed nothing")
        summary = json.loads(lines[-1])
        print("\nsimilarity matrix (targets × knowledge-base entries):", flush=True)
        subprocess.run(
            [*SIMKNOT, "matrix", str(summary["id"]), "--csv", *connection], cwd=ROOT, check=True
        )
        png = out / "similarity.png"
        subprocess.run(
            [*SIMKNOT, "matrix", str(summary["id"]), "--png", str(png), *connection],
            cwd=ROOT,
            check=True,
        )
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        print(
            f"\ndemo: sequence {summary['id']} {summary['status']} in "
            f"{time.monotonic() - started:.0f} s; heatmap {png}, summary {out / 'summary.json'}"
        )
        return 0 if summary["status"] == "succeeded" else 1
    finally:
        system.stop()
        shutil.rmtree(system.data_dir, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
