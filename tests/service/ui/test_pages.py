"""The dashboard's pages in Debian's Chromium, over a real ``simknot api`` on SQLite.

The data is written over the worker API the way a worker writes it
(``bench.support.dashboard_data``), with no worker running, so each page's content is known
exactly. The live flow with a real worker is ``tests/workers/system/test_dashboard.py``.
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import Browser, Page, expect

from bench.support.browser import PageWatch, chromium, sign_in
from bench.support.dashboard_data import Written, write_sequence
from simknot.local import LocalSystem

pytestmark = pytest.mark.slow


@dataclass
class Site:
    """The running API, its tokens and what was written into it."""

    system: LocalSystem
    user: httpx.Client
    worker: httpx.Client
    user_token: str
    worker_token: str
    written: Written
    stale_job: int
    matrix_job: int
    apgt: Written


def _client(system: LocalSystem, token: str) -> httpx.Client:
    return httpx.Client(
        base_url=system.url, headers={"Authorization": f"Bearer {token}"}, timeout=60
    )


def _matrix_result(labels: dict[str, int], targets: list[str]) -> dict[str, Any]:
    rows = []
    for t, target in enumerate(targets):
        cells = {
            label: {
                "similarity": 0.7 + 0.05 * ((t + j) % 3),
                "realised": 0.1 * ((t + 2 * j) % 3),
                "seeds_beating_trivial": j % 2,
            }
            for j, label in enumerate(labels)
        }
        chosen = max(cells, key=lambda c: cells[c]["similarity"])
        best = max(cells, key=lambda c: cells[c]["realised"])
        rows.append(
            {"target": target, "cells": cells, "spearman": 0.5, "chosen": chosen, "best": best,
             "regret": cells[best]["realised"] - cells[chosen]["realised"],
             "random_choice_regret": 0.125, "random_choice_is_best": 1 / len(cells)}
        )  # fmt: skip
    return {"rows": rows, "mean_spearman": 0.5, "mean_regret": 0.0, "chosen_is_best": 1,
            "mean_random_choice_regret": 0.125, "random_choice_is_best": 2 / len(labels),
            "targets": len(rows), "entry_ids": labels}  # fmt: skip


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Site]:
    data_dir = tmp_path_factory.mktemp("dashboard") / "data"
    data_dir.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    env |= {"SIMKNOT_DATA_DIR": str(data_dir), "SIMKNOT_RUN_REAPER": "false",
            "SIMKNOT_HEARTBEAT_TIMEOUT_SECONDS": "2"}  # fmt: skip
    system = LocalSystem(data_dir, env)
    system.start_api()
    try:
        user_token = (data_dir / "api-token").read_text().strip()
        worker_token = (data_dir / "worker-token").read_text().strip()
        user, worker = _client(system, user_token), _client(system, worker_token)
        written = write_sequence(user, worker, n_steps=6, seeds=(0, 1), points=2000)
        apgt = write_sequence(
            user, worker, n_steps=3, seeds=(0, 1), points=200, name="apgt-steps", method="apgt"
        )
        task = user.get("/api/v1/tasks", params={"limit": 1}).json()["items"][0]
        for i in range(27):  # more than a page of the list (25)
            body = {"name": f"filler-{i:02d}", "tasks": [task["id"]], "seeds": [0]}
            response = user.post("/api/v1/sequences", json=body)
            assert response.status_code == 202, response.text
        stale = user.post("/api/v1/jobs", json={"kind": "train", "task_id": task["id"]}).json()
        worker.post(f"/api/v1/worker/jobs/{stale['id']}/start", json={"worker": "lost-worker"})
        entries = user.get(f"/api/v1/knowledge-bases/{written.knowledge_base_id}/entries").json()
        labels = {f"{e['metadata']['name']} (entry {e['id']})": e["id"] for e in entries["items"]}
        task_ids = [e["task_id"] for e in entries["items"][:2]]
        kb = written.knowledge_base_id
        body = {"kind": "transfer-matrix", "task_ids": task_ids, "knowledge_base_id": kb,
                "seeds": [0], "budget": "smoke"}  # fmt: skip
        matrix = user.post("/api/v1/jobs", json=body).json()
        worker.post(f"/api/v1/worker/jobs/{matrix['id']}/start", json={"worker": "w"})
        result = _matrix_result(labels, ["ip-dense", "idp"])
        worker.post(f"/api/v1/worker/jobs/{matrix['id']}/succeed", json={"result": result})
        yield Site(system, user, worker, user_token, worker_token, written, stale["id"],
                   matrix["id"], apgt)  # fmt: skip
    finally:
        system.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with chromium() as running:
        yield running


@pytest.fixture
def page(browser: Browser, site: Site) -> Iterator[tuple[Page, PageWatch]]:
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    watch = PageWatch(site.system.url)
    watch.attach(page)
    yield page, watch
    context.close()


def test_sign_in_refuses_unknown_and_worker_tokens_then_returns_to_the_page(
    page: tuple[Page, PageWatch], site: Site
) -> None:
    tab, watch = page
    watch.expected_errors.append("status of 401")  # the unknown token's answer, by design
    tab.goto(site.system.url + "/")
    expect(tab).to_have_url(re.compile(r"/ui/sign-in\?next="))
    expect(tab.locator("#nav")).to_be_hidden()
    form = tab.get_by_test_id("sign-in")
    form.locator("input[name=token]").fill("not-a-token-" + "x" * 20)
    form.get_by_role("button", name="Sign in").click()
    expect(form).to_contain_text("Unknown token.")
    form.locator("input[name=token]").fill(site.worker_token)
    form.get_by_role("button", name="Sign in").click()
    expect(form).to_contain_text("worker token")
    tab.goto(site.system.url + "/ui/jobs")  # still signed out: the form, remembering /ui/jobs
    expect(tab).to_have_url(re.compile(r"/ui/sign-in\?next=%2Fui%2Fjobs"))
    sign_in(tab, site.system.url, site.user_token, "/ui/jobs")
    expect(tab).to_have_url(re.compile(r"/ui/jobs$"))
    expect(tab.get_by_test_id("job-row").first).to_be_visible()
    tab.get_by_test_id("sign-out").click()
    expect(tab.get_by_test_id("sign-in")).to_be_visible()
    watch.assert_clean()


def test_sequences_list_filters_and_pages(page: tuple[Page, PageWatch], site: Site) -> None:
    tab, watch = page
    sign_in(tab, site.system.url, site.user_token)
    rows = tab.get_by_test_id("sequence-row")
    expect(rows).to_have_count(25)
    tab.get_by_role("button", name="Older →").click()
    expect(rows).to_have_count(29 - 25)  # the dashboard, apgt-steps and 27 fillers
    tab.get_by_role("button", name="← Newer").click()
    expect(rows).to_have_count(25)
    tab.get_by_test_id("sequence-filter").fill("dashboard")
    expect(rows).to_have_count(1)
    row = rows.first
    expect(row).to_contain_text("succeeded")
    expect(row).to_contain_text("ip-dense, idp, halfcheetah, hopper, … (6)")
    expect(row).to_contain_text("+0.750")  # Eq. 6.1 summed over the 6 steps (0.05 × 15)
    expect(row).to_contain_text("6/6")
    tab.get_by_test_id("sequence-filter").fill("")
    tab.get_by_test_id("sequence-status").select_option("succeeded")
    expect(rows).to_have_count(2)
    expect(tab).to_have_url(re.compile(r"status=succeeded"))

    queued = site.user.get("/api/v1/sequences", params={"name": "filler-00"}).json()["items"][0]
    tab.goto(f"{site.system.url}/ui/sequences/{queued['id']}")
    tab.get_by_test_id("cancel-sequence").click()
    expect(tab.locator("h1 .status")).to_have_text("cancelled")  # the page follows it live
    expect(tab.get_by_test_id("cancel-sequence")).to_be_disabled()
    assert site.user.get(f"/api/v1/sequences/{queued['id']}").json()["status"] == "cancelled"
    watch.assert_clean()


def test_sequence_page_shows_steps_heatmap_realised_matrix_and_curves(
    page: tuple[Page, PageWatch], site: Site
) -> None:
    tab, watch = page
    sequence_id = site.written.sequence_id
    sign_in(tab, site.system.url, site.user_token, f"/ui/sequences/{sequence_id}")
    steps = tab.get_by_test_id("step-row")
    expect(steps).to_have_count(6)
    expect(steps.nth(2)).to_contain_text("halfcheetah")
    expect(steps.nth(2)).to_contain_text("+0.100")
    expect(steps.nth(2).get_by_test_id("step-eq61")).to_have_text("+0.100")
    # The transferred policy against trivial ones: step 0 transferred nothing; odd steps'
    # policies beat both, even steps' only the random one (bench.support.dashboard_data).
    skill = [steps.nth(i).get_by_test_id("step-skill") for i in range(3)]
    expect(skill[0]).to_have_text("—")
    expect(skill[1]).to_have_text("2/2 seeds > trivial")
    expect(skill[1]).to_have_attribute("title", re.compile("random -95.50, constant -1.550"))
    expect(skill[2]).to_contain_text("0/2 seeds > trivial")
    expect(skill[2]).to_contain_text("no skill carried")
    expect(skill[2]).to_have_attribute("title", re.compile("no better than a trivial policy"))
    # The transfer slot: the mode and the judge's candidates beside their returns
    # (bench.support.dashboard_data: odd steps kept a candidate, even steps refused them all).
    mode = [steps.nth(i).get_by_test_id("step-transfer-mode") for i in range(3)]
    expect(mode[0]).to_have_text("warm-start")
    expect(mode[1]).to_have_text("warm-start · judge kept 2/2")
    expect(mode[1]).to_have_attribute(
        "title", re.compile(r"seed 0: own policy 100\n  ▶ entry \d+ \(identity_env\): "
                            r"score 0.900, return 150")
    )  # fmt: skip
    expect(mode[2]).to_contain_text("judge kept 0/2")
    expect(mode[2]).to_contain_text("refused")
    expect(tab.get_by_test_id("sequence-transfer-mode")).to_have_text("warm-start (default)")

    api = site.user.get(f"/api/v1/similarity-matrices/{sequence_id}").json()
    heatmap = tab.get_by_test_id("similarity-heatmap")
    expect(heatmap).to_be_visible()
    for row in api["rows"]:
        expect(heatmap.locator("tbody th", has_text=row["label"])).to_have_count(1)
    for column in api["columns"]:
        expect(heatmap.locator("thead th", has_text=column["label"])).to_have_count(1)
    value = api["values"][5][0]
    cells = heatmap.locator("tbody tr").nth(5).locator("td")
    expect(cells.nth(0)).to_have_text(f"{value:.3f}")
    # The last step's first cell took an identity map (bench.support.dashboard_data): its learned
    # alignment's collapse is shown but nothing acted through it.
    title = re.compile(r"an identity map scored higher for 2 of 2 seeds\nstates: alignment "
                       r"collapsed \(not acted through\)")  # fmt: skip
    expect(cells.nth(0)).to_have_attribute("title", title)
    expect(heatmap.locator("tbody tr").nth(4).locator("td").nth(0)).not_to_have_attribute(
        "title", re.compile("identity")
    )
    expect(heatmap.locator("td.chosen")).to_have_count(5)  # steps 1–5 transferred

    expect(tab.get_by_test_id("transfer-realised")).to_be_visible()
    expect(tab.get_by_test_id("transfer-similarity").locator("tbody tr")).to_have_count(2)
    expect(tab.get_by_test_id("matrix-regret").first).to_contain_text("(0.125)")
    expect(tab.get_by_test_id("matrix-summary")).to_contain_text("a random choice's: 0.125")
    skill = tab.get_by_test_id("matrix-skill")  # the odd ones of the 6 sources carried skill
    expect(skill).to_have_count(2)
    expect(skill.first).to_have_text("3 of 6 sources")
    carried = re.compile(r"\(entry \d+\): 1 seed\(s\) > trivial")
    expect(skill.first).to_have_attribute("title", carried)

    chart = tab.get_by_test_id("learning-curve")
    expect(chart).to_have_attribute("data-ready", "true")
    expect(tab.get_by_role("heading", name=re.compile("Step 5: swimmer"))).to_be_visible()
    steps.nth(3).locator("td").first.click()
    expect(tab.get_by_role("heading", name=re.compile("Step 3: hopper"))).to_be_visible()
    bands = chart.locator("g.series")
    expect(bands).to_have_count(2)  # transfer and scratch
    tab.get_by_test_id("show-seeds").check()
    expect(bands).to_have_count(2 + 4)  # and each of the 2 seeds of both
    before = chart.locator("g.series path").last.get_attribute("d")
    tab.get_by_test_id("smoothing").fill("0.9")
    expect(chart.locator("g.series path").last).not_to_have_attribute("d", before or "")
    expect(chart.locator("g.phases text")).to_have_count(3)  # fbo and training share a label
    expect(chart.locator("g.phases")).to_contain_text("fbo → training")
    expect(tab.get_by_test_id("apgt-selections")).to_be_hidden()  # a simknot sequence
    watch.assert_clean()


def test_an_apgt_step_shows_which_source_critic_each_update_followed(
    page: tuple[Page, PageWatch], site: Site
) -> None:
    tab, watch = page
    written = site.apgt
    sign_in(tab, site.system.url, site.user_token, f"/ui/sequences/{written.sequence_id}")
    steps = tab.get_by_test_id("step-row")
    expect(steps).to_have_count(3)
    panel = tab.get_by_test_id("apgt-selections")
    steps.nth(2).locator("td").first.click()
    expect(panel).to_contain_text("APGT source selections (step 2)")
    sources = panel.get_by_test_id("apgt-source")
    expect(sources).to_have_count(2)  # the entries of steps 0 and 1
    # Each of 2 seeds chose step 1's entry twice and step 0's once: 4/6 and 2/6, most first.
    expect(sources.nth(0)).to_contain_text(f"entry {written.entry_ids[1]}")
    expect(sources.nth(0)).to_contain_text("4 / 6")
    expect(sources.nth(0)).to_contain_text("67 %")
    expect(sources.nth(1)).to_contain_text(f"entry {written.entry_ids[0]}")
    expect(sources.nth(1)).to_contain_text("2 / 6")
    expect(steps.nth(2)).to_contain_text(f"entry {written.entry_ids[1]}")  # the step's source
    steps.nth(0).locator("td").first.click()
    expect(panel).to_contain_text("APGT source selections (step 0)")
    expect(panel).to_contain_text("APGT ran as plain PPO")
    watch.assert_clean()


def test_jobs_table_marks_stale_jobs_and_job_page_shows_events_and_runs(
    page: tuple[Page, PageWatch], site: Site
) -> None:
    tab, watch = page
    time.sleep(2.5)  # past the 2 s heartbeat timeout of this API
    sign_in(tab, site.system.url, site.user_token, "/ui/jobs?kind=train")
    row = tab.locator(f"[data-testid=job-row][data-id='{site.stale_job}']")
    expect(row).to_have_attribute("data-stale", "true")
    expect(row.get_by_test_id("stale")).to_be_visible()
    expect(row).to_contain_text("lost-worker")
    expect(tab.get_by_test_id("job-row")).to_have_count(1)

    tab.goto(f"{site.system.url}/ui/jobs/{site.written.job_id}")
    expect(tab.get_by_test_id("job-spec")).to_contain_text('"kind": "sequence"')
    events = tab.get_by_test_id("job-event")
    expect(events.first).to_be_visible()
    expect(tab.locator("table", has=events.first)).to_contain_text("started")
    expect(tab.get_by_role("heading", name="Runs (24)")).to_be_visible()
    tab.get_by_label(f"pick run {site.written.run_ids[0]}", exact=True).check()
    tab.get_by_label(f"pick run {site.written.run_ids[2]}", exact=True).check()
    tab.get_by_test_id("compare-selected").click()
    expect(tab).to_have_url(re.compile(r"/ui/compare\?runs="))
    diff = tab.get_by_test_id("config-diff-row")
    expect(tab.locator("[data-testid=config-diff-row][data-key='config.method']")).to_contain_text(
        '"sac"'
    )
    expect(diff.first).to_be_visible()
    expect(tab.get_by_test_id("learning-curve")).to_have_attribute("data-ready", "true")

    tab.goto(f"{site.system.url}/ui/jobs/{site.matrix_job}")
    expect(tab.get_by_test_id("transfer-realised")).to_be_visible()
    watch.assert_clean()


def test_knowledge_base_page_shows_entries_forgetting_and_lineage(
    page: tuple[Page, PageWatch], site: Site
) -> None:
    tab, watch = page
    kb = site.written.knowledge_base_id
    sign_in(tab, site.system.url, site.user_token, f"/ui/knowledge-bases/{kb}")
    rows = tab.get_by_test_id("kb-entry-row")
    expect(rows).to_have_count(6)
    first = tab.locator(f"[data-testid=kb-entry-row][data-id='{site.written.entry_ids[0]}']")
    expect(first).to_contain_text("ip-dense")
    expect(first).to_contain_text("9,000")  # the stored return
    expect(first).to_contain_text("19,990")  # the dataset's transitions
    expect(first.get_by_test_id("forgetting")).to_contain_text("after seq")
    expect(first.get_by_test_id("forgetting")).to_contain_text("-100.0")
    expect(tab.get_by_test_id("lineage").locator("li")).to_have_count(5)
    watch.assert_clean()


def _bytes(count: int) -> str:
    """dom.js's ``bytes``: decimal units, one decimal below 10."""
    units, value, unit = ["B", "kB", "MB", "GB", "TB"], float(count), 0
    while value >= 1000 and unit < len(units) - 1:
        value, unit = value / 1000, unit + 1
    return f"{count} B" if unit == 0 else f"{value:.{1 if value < 10 else 0}f} {units[unit]}"


def test_knowledge_base_list_shows_what_each_costs(
    page: tuple[Page, PageWatch], site: Site
) -> None:
    tab, watch = page
    kb = site.user.get(f"/api/v1/knowledge-bases/{site.written.knowledge_base_id}").json()
    assert kb["n_entries"] == 6 and kb["memory_bytes"] > 0
    sign_in(tab, site.system.url, site.user_token, "/ui/knowledge-bases")
    row = tab.get_by_test_id("kb-row").filter(has_text=kb["name"])
    expect(row.get_by_test_id("kb-memory")).to_have_text(_bytes(kb["memory_bytes"]))
    expect(row.get_by_test_id("kb-disk")).to_have_text(_bytes(kb["disk_bytes"]))
    expect(row).to_contain_text(f"{kb['n_stored_transitions']:,}")
    watch.assert_clean()


def test_pages_refuse_other_origins() -> None:
    """The shell's policy: scripts, styles, images and requests from this origin only."""
    from service.ui.routes import CONTENT_SECURITY_POLICY

    directives = dict(d.strip().split(" ", 1) for d in CONTENT_SECURITY_POLICY.split(";"))
    assert directives["default-src"] == "'none'"
    for name in ("script-src", "style-src", "connect-src"):
        assert directives[name] == "'self'", name
    static = Path(__file__).resolve().parents[3] / "service" / "ui" / "static"
    for path in static.rglob("*"):
        if path.is_file():
            text = path.read_text()
            foreign = re.findall(r"(?:https?:)?//[a-z0-9.-]+\.[a-z]{2,}", text)
            assert foreign in ([], ["http://www.w3.org"]), (path.name, foreign)
