import json
from pathlib import Path

import pytest
import torch

from workers.cli.main import main


def _last_json(capsys: pytest.CaptureFixture[str]) -> dict:
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("runs")
    for name, env, reward in [
        ("ip", "InvertedPendulum-v5", "dense"),
        ("idp", "InvertedDoublePendulum-v5", "default"),
    ]:
        main(
            [
                "train",
                "--env",
                env,
                "--reward",
                reward,
                "--steps",
                "400",
                "--seeds",
                "5",
                "--eval-every",
                "400",
                "--eval-episodes",
                "1",
                "--no-progress",
                "--out",
                str(root / name),
            ]
        )
    return root


def test_kb_align_similarity_and_transfer_chain(runs: Path, tmp_path: Path, capsys) -> None:
    kb = tmp_path / "kb"
    for name in ("ip", "idp"):
        assert (
            main(["kb", "add", "--kb", str(kb), "--run", str(runs / name), "--model-epochs", "3"])
            == 0
        )
    capsys.readouterr()
    main(["kb", "list", "--kb", str(kb)])
    listing = _last_json(capsys)
    assert [e["task"]["env_id"] for e in listing["entries"]] == [
        "InvertedPendulum-v5",
        "InvertedDoublePendulum-v5",
    ]
    # `simknot train` wrote each state's value; `kb add` distilled them into a critic.
    assert (runs / "ip" / "seed_5" / "state_values.npy").exists()
    assert all(e["critic"] is not None for e in listing["entries"])

    source = runs / "idp" / "seed_5" / "dataset.npz"
    target = runs / "ip" / "seed_5" / "dataset.npz"
    assert (
        main(
            [
                "align",
                "--source",
                str(source),
                "--target",
                str(target),
                "--epochs",
                "2",
                "--out",
                str(tmp_path / "al"),
            ]
        )
        == 0
    )
    aligned = _last_json(capsys)
    assert set(aligned["diagnostics"]) == {"states", "actions", "collapsed"}
    assert ("warning" in aligned) == aligned["diagnostics"]["collapsed"]
    assert len(aligned["states"]["seconds_per_epoch"]) == 2
    assert set(aligned["states"]["final_losses"]) >= {"alignment", "geometry", "total"}
    assert (tmp_path / "al" / "states.pt").exists()

    assert (
        main(
            [
                "similarity",
                "--source",
                str(source),
                "--target",
                str(target),
                "--alignment",
                str(tmp_path / "al"),
                "--model-epochs",
                "3",
                "--device",
                "auto",
                "--out",
                str(tmp_path / "sim"),
            ]
        )
        == 0
    )
    score = _last_json(capsys)
    assert score["device"].startswith("cuda:" if torch.cuda.is_available() else "cpu")
    assert score["n_rows"] == 400 and score["score"] == pytest.approx(1 - score["mean_reward_gap"])
    # IDP (11-dim states) against IP (4): no identity between these spaces; the dynamics fit
    # competes with the given alignment, and the map that agrees best with Φ̂_X is scored.
    assert set(score["reference_scores"]) == {"collapse", "uniform", "dynamics"}
    assert set(score["dynamics_errors"]) == {"reba", "dynamics"}
    assert score["mapping"] in ("reba", "dynamics")
    assert score["margin"] == pytest.approx(score["score"] - score["reference_scores"]["collapse"])
    assert score["diagnostics"]["states"]["code_cosine"] <= 1.0

    assert (
        main(
            [
                "transfer",
                "--target-env",
                "InvertedPendulum-v5",
                "--reward",
                "dense",
                "--kb",
                str(kb),
                "--method",
                "simknot",
                "--budget",
                "smoke",
                "--seeds",
                "0",
                "--no-progress",
                "--out",
                str(tmp_path / "tr"),
            ]
        )
        == 0
    )
    transfer = _last_json(capsys)
    assert transfer["device"] == "cpu" and transfer["budget"]["device"] == "cpu"
    names = ["sampling", "judging", "transfer", "fbo", "training"]  # the default: warm-start
    assert transfer["transfer_mode"] == "warm-start"
    judged = transfer["judge"][0]
    if judged["refused"]:  # the target's own policy beat every candidate: no transfer
        names = ["sampling", "judging", "training", "training"]
        assert transfer["chosen_entry"] == [None]
    else:
        assert transfer["chosen_entry"][0] in {e["id"] for e in listing["entries"]}
    assert [p["name"] for p in transfer["phases"]] == names
    assert {c["entry_id"] for c in judged["candidates"]} <= {e["id"] for e in listing["entries"]}
    similarity = json.loads((tmp_path / "tr" / "similarity.json").read_text())
    assert set(similarity["0"]) == {e["id"] for e in listing["entries"]}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["align", "--source", "missing.npz", "--target", "x.npz", "--out", "o"], "no such"),
        (
            ["transfer", "--target-env", "Nope-v0", "--kb", ".", "--budget", "smoke", "--out", "o"],
            "env_id",
        ),
        (
            [
                "transfer",
                "--target-env",
                "InvertedPendulum-v5",
                "--kb",
                ".",
                "--budget",
                '{"profile": "smoke", "bogus": 1}',
                "--out",
                "o",
            ],
            "bogus",
        ),
        (
            [
                "transfer",
                "--target-env",
                "InvertedPendulum-v5",
                "--kb",
                ".",
                "--out",
                "o",
                "--transfer-mode",
                "magic",
            ],
            "--transfer-mode 'magic'",
        ),
        (
            [
                "transfer",
                "--target-env",
                "InvertedPendulum-v5",
                "--kb",
                ".",
                "--out",
                "o",
                "--budget",
                '{"profile": "smoke", "transfer_mode": "seed"}',
                "--transfer-mode",
                "roll-in",
            ],
            "disagrees",
        ),
        (
            ["experiment", "transfer-matrix", "--kb", ".", "--out", "o", "--transfer-mode", "copy"],
            "--transfer-mode 'copy'",
        ),
        (["kb", "add", "--kb", "k", "--run", "."], "--run"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], message: str, tmp_path: Path, capsys, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "o").exists() and not (tmp_path / "k").exists()


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has the GPU asked for")
@pytest.mark.parametrize(
    ("command", "device_args", "message"),
    [
        ("align", ["--device", "cuda"], "--device: device 'cuda' was asked for, but this worker"),
        ("similarity", ["--device", "gpu"], "--device: unknown device 'gpu'"),
        ("transfer", ["--budget", '{"profile": "smoke", "device": "cuda:1"}'], "no CUDA device"),
    ],
)
def test_a_device_this_machine_lacks_is_one_line_and_exit_2(
    command: str, device_args: list[str], message: str, runs: Path, tmp_path: Path, capsys
) -> None:
    datasets = ["--source", str(runs / "idp" / "seed_5" / "dataset.npz")]
    datasets += ["--target", str(runs / "ip" / "seed_5" / "dataset.npz")]
    if command == "transfer":
        datasets = ["--target-env", "InvertedPendulum-v5", "--kb", str(tmp_path)]
    with pytest.raises(SystemExit) as exit_info:
        main([command, *datasets, *device_args, "--out", str(tmp_path / "o")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "o").exists()


def test_similarity_rejects_an_alignment_of_other_spaces(
    runs: Path, tmp_path: Path, capsys
) -> None:
    ip = runs / "ip" / "seed_5" / "dataset.npz"
    idp = runs / "idp" / "seed_5" / "dataset.npz"
    main(
        [
            "align",
            "--source",
            str(idp),
            "--target",
            str(ip),
            "--epochs",
            "1",
            "--out",
            str(tmp_path / "al"),
        ]
    )
    with pytest.raises(SystemExit):
        main(
            [
                "similarity",
                "--source",
                str(ip),
                "--target",
                str(idp),
                "--alignment",
                str(tmp_path / "al"),
                "--out",
                str(tmp_path / "sim"),
            ]
        )
    assert "other sizes" in capsys.readouterr().err
    assert not (tmp_path / "sim").exists()


def test_a_collapsed_alignment_is_warned_about(runs: Path, tmp_path: Path, capsys) -> None:
    source = runs / "idp" / "seed_5" / "dataset.npz"
    target = runs / "ip" / "seed_5" / "dataset.npz"
    args = ["--source", str(source), "--target", str(target), "--epochs", "1"]
    assert (
        main(["align", *args, "--reba-variant", "seed-literal", "--out", str(tmp_path / "a")]) == 0
    )
    captured = capsys.readouterr()
    summary = json.loads(captured.out.strip().splitlines()[-1])
    # One epoch of the seed-literal variant on a few hundred rows: its states collapse.
    assert summary["diagnostics"]["states"]["collapsed"] is True
    assert "collapsed" in summary["warning"]
    told = [line for line in captured.err.splitlines() if not line.startswith("progress: ")]
    assert told[0].startswith("warning: the alignment of states")


def test_similarity_between_same_sized_spaces_lets_the_identity_compete(
    runs: Path, tmp_path: Path, capsys
) -> None:
    data = runs / "ip" / "seed_5" / "dataset.npz"  # a task against itself: the identity is right
    argv = ["similarity", "--source", str(data), "--target", str(data), "--epochs", "1"]
    argv += ["--model-epochs", "2"]
    # Two epochs leave Φ̂_X too rough to rank maps by their dynamics: Eq. 5.12 decides here.
    assert main([*argv, "--no-dynamics-map", "--out", str(tmp_path / "both")]) == 0
    both = _last_json(capsys)
    assert both["mapping"] == "identity_env"
    assert both["score"] == both["reference_scores"]["identity_env"] > both["learned_score"]
    assert "warning" not in both  # nothing acts through the learned map, collapsed or not
    record = json.loads((tmp_path / "both" / "run.json").read_text())
    assert record["identity_candidate"] is True

    assert main([*argv, "--learned-only", "--out", str(tmp_path / "learned")]) == 0
    learned = _last_json(capsys)
    assert learned["mapping"] in ("reba", "dynamics")  # learned maps only: no identity
    assert set(learned["dynamics_errors"]) == {"reba", "identity_env", "dynamics"}
    record = json.loads((tmp_path / "learned" / "run.json").read_text())
    assert record["identity_candidate"] is False and record["candidate_maps"] == ["dynamics"]
    assert (tmp_path / "learned" / "alignment" / "dynamics_states.json").exists()

    only_reba = [*argv, "--learned-only", "--no-dynamics-map", "--out", str(tmp_path / "reba")]
    assert main(only_reba) == 0
    reba = _last_json(capsys)
    assert reba["mapping"] == "reba" and reba["dynamics_errors"] == {}
    assert reba["score"] == both["learned_score"]  # the same seed, the same learned map
    assert main([*argv, "--reba-variant", "seed-literal", "--out", str(tmp_path / "lit")]) == 0
    assert _last_json(capsys)["mapping"] == "reba"  # the seed as written: learned maps only


def test_similarity_reports_progress_for_every_phase(runs: Path, tmp_path: Path, capsys) -> None:
    source = runs / "idp" / "seed_5" / "dataset.npz"
    target = runs / "ip" / "seed_5" / "dataset.npz"
    argv = ["similarity", "--source", str(source), "--target", str(target), "--epochs", "1"]
    argv += ["--reba-variant", "seed-literal"]  # the variant that reads neighbour indices
    assert main([*argv, "--model-epochs", "2", "--out", str(tmp_path / "s")]) == 0
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert all(line.startswith(("progress: ", "warning: ")) for line in lines), lines
    phases = [
        "indexing the source",
        "indexing the target",
        "aligning (ReBA",
        "fitting the source's reward and transition models",
        "fitting the target's reward model",
        "scoring Eq. 5.12",
    ]
    started = [
        next(i for i, ln in enumerate(lines) if ln.startswith(f"progress: {p}")) for p in phases
    ]
    assert started == sorted(started)  # in the order they run
    for phase in phases:
        assert any(ln.startswith(f"progress: {phase}") and ": done in " in ln for ln in lines)
    # Counted work reports its end: every row indexed, every model epoch.
    assert any(ln.startswith("progress: indexing the target states: 400/400 rows") for ln in lines)
    assert any(ln.startswith("progress: source models: 2/2 epochs") for ln in lines)
    assert json.loads(captured.out.strip().splitlines()[-1])["n_rows"] == 400

    # The default variant's geometry term reads no neighbours: nothing is indexed.
    default = ["similarity", "--source", str(source), "--target", str(target), "--epochs", "1"]
    assert main([*default, "--model-epochs", "1", "--out", str(tmp_path / "d")]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert not any("indexing" in line for line in lines)
    assert any(line.startswith("progress: normalising the source (") for line in lines)


def test_experiment_transfer_matrix(runs: Path, tmp_path: Path, capsys) -> None:
    kb = tmp_path / "kb"
    for name in ("ip", "idp"):
        assert (
            main(["kb", "add", "--kb", str(kb), "--run", str(runs / name), "--model-epochs", "2"])
            == 0
        )
    capsys.readouterr()
    out = tmp_path / "matrix"
    argv = ["experiment", "transfer-matrix", "--kb", str(kb), "--budget", "smoke", "--seeds", "0,1"]
    assert main([*argv, "--targets", "InvertedPendulum-v5-dense", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert summary["targets"] == 1 and summary["mean_spearman"] is None  # two sources: no ρ
    matrix = json.loads((out / "matrix.json").read_text())
    (row,) = matrix["rows"]
    # The regret beside its trivial reference, a source drawn at random from those rated.
    rated = [c["realised"] for c in row["cells"].values() if c["realised"] is not None]
    assert summary["mean_random_choice_regret"] == pytest.approx(
        max(rated) - sum(rated) / len(rated)
    )
    assert summary["random_choice_is_best"] == pytest.approx(1 / len(rated))
    assert row["target"] == "InvertedPendulum-v5-dense"
    assert set(row["cells"]) == {"InvertedPendulum-v5-dense", "InvertedDoublePendulum-v5"}
    assert row["chosen"] in row["cells"]
    assert row["regret"] is None or row["regret"] >= 0
    assert "| InvertedPendulum-v5-dense |" in (out / "matrix.md").read_text()
    assert (out / "matrix.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((out / "run.json").read_text())["kind"] == "transfer-matrix"
    assert "matrix" in captured.err  # the progress bar

    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--targets", "Nope-v0", "--out", str(tmp_path / "bad")])
    assert exit_info.value.code == 2
    assert "--targets: unknown Nope-v0" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_a_dataset_without_bounds_gets_the_datas_own_with_a_notice(
    runs: Path, tmp_path: Path, capsys
) -> None:
    """A bring-your-own dataset need not carry bounds: they come from its data, recorded so."""
    from workers.core.dataset import Dataset

    recorded = Dataset.load(runs / "ip" / "seed_5" / "dataset.npz")
    bare = tmp_path / "bare.npz"
    Dataset(**{k: getattr(recorded, k) for k in DATASET_FIELDS}).save(bare)
    assert Dataset.load(bare).bounds is None
    source = runs / "idp" / "seed_5" / "dataset.npz"
    args = ["--source", str(source), "--target", str(bare), "--epochs", "1"]
    assert main(["align", *args, "--out", str(tmp_path / "a")]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert summary["bounds"] == {"source": "dataset", "target": "data"}
    assert "notice: --target has no normalisation bounds" in captured.err
    assert "--source" not in captured.err
    record = json.loads((tmp_path / "a" / "run.json").read_text())
    assert record["bounds"] == {"source": "dataset", "target": "data"}


DATASET_FIELDS = ("obs", "actions", "rewards", "next_obs", "terminated", "truncated")


def test_kb_add_bounds_the_stored_transitions(runs: Path, tmp_path: Path, capsys) -> None:
    kb = tmp_path / "kb"
    argv = ["kb", "add", "--kb", str(kb), "--run", str(runs / "ip"), "--model-epochs", "1"]
    assert main([*argv, "--max-transitions", "150"]) == 0
    added = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert added["n_stored"] == 150 and added["n_transitions"] > 150
    assert added["subsample"]["rule"] == "reward-stratified"
    assert main(["kb", "list", "--kb", str(kb)]) == 0
    (listed,) = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["entries"]
    assert listed["n_stored"] == 150


def test_apgt_transfers_through_the_mappings_and_its_run_becomes_an_entry(
    runs: Path, tmp_path: Path, capsys
) -> None:
    kb = tmp_path / "kb"
    for name in ("ip", "idp"):
        main(["kb", "add", "--kb", str(kb), "--run", str(runs / name), "--model-epochs", "3"])
    capsys.readouterr()
    argv = ["transfer", "--target-env", "InvertedPendulum-v5", "--kb", str(kb), "--method",
            "apgt", "--budget", "smoke", "--seeds", "0,1", "--no-progress"]  # fmt: skip
    assert main([*argv, "--out", str(tmp_path / "apgt")]) == 0
    printed = _last_json(capsys)
    assert printed["method"] == "apgt" and len(printed["sources"]) == 2
    assert printed["skipped"] == {} and printed["chosen_entry"][0] in printed["sources"]
    summary = json.loads((tmp_path / "apgt" / "summary.json").read_text())
    assert {s["seed_index"] for s in summary["selections"]} == {0, 1}
    assert (tmp_path / "apgt" / "seed_1" / "state_values.npy").exists()

    # APGT's own run is an entry too (a PPO policy, its critic), and a SimKnoT source.
    assert main(["kb", "add", "--kb", str(kb), "--run", str(tmp_path / "apgt")]) == 0
    added = _last_json(capsys)
    assert added["critic"] is not None
    policy = json.loads((kb / "entries" / added["entry_id"] / "policy.json").read_text())
    assert policy["kind"] == "ppo"
    simknot = [
        "transfer",
        "--target-env",
        "InvertedPendulum-v5",
        "--reward",
        "dense",
        "--kb",
        str(kb),
        "--budget",
        "smoke",
        "--no-progress",
        "--out",
        str(tmp_path / "sk"),
    ]
    assert main(simknot) == 0  # fmt: skip
    assert added["entry_id"] in _last_json(capsys)["similarity"][0]
    # Its only source: SimKnoT transfers through its PPO policy (Algorithm 2).
    alone = tmp_path / "alone"
    assert main(["kb", "add", "--kb", str(alone), "--run", str(tmp_path / "apgt")]) == 0
    only = _last_json(capsys)["entry_id"]
    simknot[simknot.index(str(kb))] = str(alone)
    simknot[-1] = str(tmp_path / "through-ppo")
    assert main(simknot) == 0
    printed = capsys.readouterr()
    transferred = json.loads(printed.out.strip().splitlines()[-1])
    assert transferred["transferred"] and transferred["chosen_entry"] == [only]
    period = next(p for p in transferred["phases"] if p["name"] == "transfer")
    check = transferred["skill_check"]  # the policy through PPO's maps, beside trivial ones
    assert check["period"] == [period["start_step"], period["end_step"]]
    if check["warning"] is not None:
        assert f"warning: {check['warning']}" in printed.err


def test_mappings_are_for_apgt_only_and_a_bad_file_is_one_line(
    runs: Path, tmp_path: Path, capsys
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("tasks: [1, 2]\n")
    base = ["transfer", "--target-env", "InvertedPendulum-v5", "--kb", str(tmp_path),
            "--budget", "smoke", "--out", str(tmp_path / "o")]  # fmt: skip
    for extra, message in [
        (["--method", "apgt", "--mappings", str(bad)], "a mappings file has a `tasks` mapping"),
        (["--method", "sac", "--mappings", str(bad)], "only apgt reads state mappings"),
    ]:
        with pytest.raises(SystemExit) as exit_info:
            main([*base, *extra])
        assert exit_info.value.code == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "o").exists()
