from workers.reports.writer import _transfer_slot_line


def test_the_report_names_the_mode_and_every_judged_candidate() -> None:
    verdict = {
        "own_return": 40.0,
        "candidates": [
            {"entry_id": "e0", "mapping": "identity_env", "score": 0.91, "episode_return": 1230.0},
            {"entry_id": "e1", "mapping": "reba", "score": 0.88, "episode_return": -264.0},
        ],
        "chosen": 0,
        "refused": False,
    }
    refused = {**verdict, "own_return": 2000.0, "chosen": None, "refused": True}
    line = _transfer_slot_line(
        {"transfer_mode": "warm-start", "judge": [verdict, refused]}, {"e0": "0: halfcheetah"}
    )
    assert line.startswith("Transfer mode `warm-start`; the judge: seed 0: own policy 40; ")
    assert "0: halfcheetah via identity_env (score 0.91, return 1230)" in line
    assert "e1 via reba (score 0.88, return -264); kept #1" in line
    assert line.endswith(
        "seed 1: own policy 2000; 0: halfcheetah via identity_env (score 0.91, "
        "return 1230), e1 via reba (score 0.88, return -264); refused all."
    )
    assert _transfer_slot_line({"transfer_mode": "seed", "judge": None}, {}) == (
        "Transfer mode `seed` (unjudged)."
    )
