"""The niceness bench times every copy of every arrangement against the work alone."""

from __future__ import annotations

from bench.niceness import measure


def test_every_arrangement_times_each_copy_against_the_work_alone() -> None:
    report = measure("InvertedPendulum-v5", steps=200, repeats=1)

    assert {name: len(runs[0]) for name, runs in report["seconds"].items()} == {
        "alone": 1, "beside_equal": 2, "beside_niced": 3,
    }  # fmt: skip
    assert all(s > 0 for runs in report["seconds"].values() for s in runs[0])
    alone = report["seconds"]["alone"][0][0]
    assert report["alone_mean_s"] == round(alone, 3)
    first = report["seconds"]["beside_niced"][0][0]
    assert report["nice0_slowdown"]["beside_niced"] == [round(first / alone, 3)]
    assert report["niceness"]["beside_niced"] == [0, 10, 19]
