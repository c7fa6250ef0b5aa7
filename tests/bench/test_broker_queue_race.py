"""The broker race bench starts workers together on fresh brokers and counts crashes."""

from __future__ import annotations

from bench.broker_queue_race import measure


def test_workers_starting_together_on_simknots_broker_never_crash() -> None:
    report = measure(trials=2, processes=3)

    assert report["starts_total"] == 6
    assert set(report["crashed_per_trial"]) == {"kombu_reference", "simknot"}
    assert all(len(counts) == 2 for counts in report["crashed_per_trial"].values())
    assert report["crashed_total"]["simknot"] == 0
    reference = report["crashed_per_trial"]["kombu_reference"]
    assert report["crashed_total"]["kombu_reference"] == sum(reference) <= 6
