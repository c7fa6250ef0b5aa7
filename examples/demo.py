"""``make demo``: the main job on the embedded default, end to end.

Starts ``simknot serve`` (API + one worker, SQLite database and broker, local artifacts) on a
temporary data dir, submits ``examples/lifelong-smoke.yaml``, follows it with a progress bar,
prints the similarity matrix and the transfer results, writes the heatmap PNG to
``runs/demo/similarity.png``, and stops the server.
"""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SIMKNOT = [sys.executable, "-m", "workers.cli.main"]


def free_port() -> int:
    """A port nothing listens on."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def wait_ready(url: str, server: subprocess.Popen[bytes], seconds: float = 120) -> None:
    """Until ``/readyz`` answers 200 (or the server exits)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if server.poll() is not None:
            raise SystemExit(f"simknot serve exited with status {server.returncode}")
        try:
            with urllib.request.urlopen(f"{url}/readyz", timeout=2) as response:
                if response.status == 200:
                    return
        except OSError:
            pass
        time.sleep(0.5)
    raise SystemExit(f"simknot serve was not ready after {seconds:.0f} s")


def stop(server: subprocess.Popen[bytes], seconds: float = 90) -> None:
    """SIGTERM ``simknot serve`` (it stops its worker too); SIGKILL after ``seconds``."""
    server.terminate()
    try:
        server.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        server.kill()


def main() -> int:
    """Run the demo; 0 if the sequence succeeded."""
    data_dir = Path(tempfile.mkdtemp(prefix="simknot-demo-"))
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    out = ROOT / "runs" / "demo"
    out.mkdir(parents=True, exist_ok=True)
    log = (data_dir / "serve.log").open("wb")
    print(f"demo: starting simknot serve on {url} (data in {data_dir})", flush=True)
    started = time.monotonic()
    server = subprocess.Popen(
        [
            *SIMKNOT,
            "serve",
            "--data-dir",
            str(data_dir),
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        wait_ready(url, server)
        connection = ["--data-dir", str(data_dir), "--api-url", url]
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
        stop(server)
        log.close()
        shutil.rmtree(data_dir, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
