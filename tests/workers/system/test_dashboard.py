"""The dashboard with a real worker: a sequence seen progressing live, a job cancelled.

In Debian's Chromium (``bench/support/browser.py``), on the embedded default (SQLite database and
broker): sign in, submit a smoke sequence through the API, watch its page update without a
reload until it ends, read the heatmap and the curves, cancel a running job from the jobs
table. No console error, no request off the machine.
"""

from __future__ import annotations

import time

import pytest
from playwright.sync_api import expect

from bench.support.browser import PageWatch, chromium, sign_in
from simknot.local import LocalSystem

pytestmark = pytest.mark.slow

TASKS = [
    {"name": "ip-dense", "env_id": "InvertedPendulum-v5", "reward": "dense"},
    {"name": "idp", "env_id": "InvertedDoublePendulum-v5"},
]


@pytest.mark.parametrize("system", ["sqlite"], indirect=True)
def test_dashboard_follows_a_live_sequence_and_cancels_a_job(system: LocalSystem) -> None:
    token = (system.data_dir / "api-token").read_text().strip()
    client = system.client()
    with chromium() as browser:
        context = browser.new_context(viewport={"width": 1400, "height": 1000})
        page = context.new_page()
        watch = PageWatch(system.url)
        watch.attach(page)
        sign_in(page, system.url, token)

        body = {"name": "live", "tasks": TASKS, "budget": "smoke", "seeds": [0, 1]}
        created = client.post("/sequences", json=body).json()
        page.goto(f"{system.url}/ui/sequences/{created['id']}")
        page.evaluate("window.__sameDocument = true")
        steps = page.get_by_test_id("step-row")
        expect(steps).to_have_count(2)
        seen: list[tuple[str, ...]] = []
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            statuses = tuple(steps.evaluate_all("rows => rows.map(r => r.dataset.status)"))
            if not seen or seen[-1] != statuses:
                seen.append(statuses)
            if statuses == ("succeeded", "succeeded"):
                break
            time.sleep(0.2)
        assert seen[-1] == ("succeeded", "succeeded"), (seen, system.logs())
        assert any(s != ("succeeded", "succeeded") for s in seen), seen  # it changed in view
        assert page.evaluate("window.__sameDocument") is True  # no reload happened
        expect(page.locator("h1 .status")).to_have_text("succeeded", timeout=20_000)

        sequence = client.get(f"/sequences/{created['id']}").json()
        matrix = client.get(f"/similarity-matrices/{sequence['similarity_matrix_id']}").json()
        heatmap = page.get_by_test_id("similarity-heatmap")
        cell = heatmap.locator("tbody tr").nth(1).locator("td").first
        expect(cell).to_have_text(f"{matrix['values'][1][0]:.3f}")
        expect(heatmap.locator("tbody th").nth(1)).to_have_text(matrix["rows"][1]["label"])
        chart = page.get_by_test_id("learning-curve")
        expect(chart).to_have_attribute("data-ready", "true")
        assert int(chart.get_attribute("data-points") or 0) > 0
        expect(chart.locator("g.series")).to_have_count(2)  # transfer and scratch bands

        task_id = sequence["steps"][0]["task_id"]
        job = client.post(
            "/jobs", json={"kind": "train", "task_id": task_id, "budget": "cpu", "seeds": [0]}
        ).json()
        page.get_by_role("link", name="Jobs").click()
        row = page.locator(f"[data-testid=job-row][data-id='{job['id']}']")
        expect(row).to_have_attribute("data-status", "running", timeout=60_000)
        row.get_by_test_id("cancel-job").click()
        expect(row).to_have_attribute("data-status", "cancelled", timeout=30_000)
        assert client.get(f"/jobs/{job['id']}").json()["status"] == "cancelled"
        watch.assert_clean()
        context.close()
