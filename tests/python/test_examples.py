"""Smoke tests of the training example and its plots, so they never rot (heavy training stays
out of the suite: these run a few hundred steps)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest
from conftest import REPO

TRAIN = REPO / "examples" / "train_sac.py"
PLOT = REPO / "examples" / "plot_results.py"


def train(out, *args: str) -> subprocess.CompletedProcess:
    cmd = [
        sys.executable,
        str(TRAIN),
        "--out",
        str(out),
        "--num-envs",
        "2",
        "--learning-starts",
        "100",
        "--batch-size",
        "32",
        "--hidden",
        "16",
        "16",
        "--quiet",
        *args,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def rows(path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(("algo", "scenario"), [("sbx", "case1"), ("sb3", "case2")])
def test_training_runs_logs_every_episode_and_keeps_the_task(
    tmp_path, algo: str, scenario: str
) -> None:
    run = train(
        tmp_path,
        "--algo",
        algo,
        "--scenario",
        scenario,
        "--shield",
        "exact",
        "--total-steps",
        "1200",
        "--checkpoint-every",
        "600",
    )
    assert run.returncode == 0, run.stderr
    log = tmp_path / f"{scenario}-exact-s0" / "episodes.csv"
    episodes = rows(log)
    # 1200 environment steps over 2 environments = 4 episodes of 300 steps.
    assert len(episodes) == 4
    assert all(r["satisfied"] == "1" for r in episodes), "the exact shield keeps every episode"
    assert {r["env_steps"] for r in episodes} == {"600", "1200"}
    state = json.loads((tmp_path / f"{scenario}-exact-s0" / "progress.json").read_text())
    assert state["done"] and state["env_steps"] == 1200


def test_a_cut_run_resumes_from_its_checkpoint(tmp_path) -> None:
    first = train(
        tmp_path,
        "--algo",
        "sb3",
        "--shield",
        "none",
        "--total-steps",
        "600",
        "--checkpoint-every",
        "300",
    )
    assert first.returncode == 0, first.stderr
    folder = tmp_path / "case1-none-s0"
    state = json.loads((folder / "progress.json").read_text())
    assert state["env_steps"] == 600
    # Asking for more steps continues the same run.
    more = train(
        tmp_path,
        "--algo",
        "sb3",
        "--shield",
        "none",
        "--total-steps",
        "1200",
        "--checkpoint-every",
        "300",
    )
    assert more.returncode == 0, more.stderr
    assert "resuming at 600 steps" in more.stderr
    episodes = rows(folder / "episodes.csv")
    assert len(episodes) == 4 and episodes[-1]["env_steps"] == "1200"
    assert [int(r["episode"]) for r in episodes] == list(range(4))
    # Without its replay buffer a run still extends: it refills the buffer before updating.
    (folder / "replay_buffer.pkl").unlink()
    again = train(
        tmp_path,
        "--algo",
        "sb3",
        "--shield",
        "none",
        "--total-steps",
        "1800",
        "--checkpoint-every",
        "300",
    )
    assert again.returncode == 0, again.stderr
    assert len(rows(folder / "episodes.csv")) == 6


def test_plots_and_table_come_from_the_logs(tmp_path) -> None:
    results = tmp_path / "results"
    for shield in ("none", "exact"):
        run = train(results, "--algo", "sb3", "--shield", shield, "--total-steps", "600")
        assert run.returncode == 0, run.stderr
    docs = tmp_path / "docs"
    out = subprocess.run(
        [
            sys.executable,
            str(PLOT),
            "--results",
            str(results),
            "--docs",
            str(docs),
            "--algo",
            "sb3",
            "--bins",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    for name in ("learning_curves.png", "satisfaction.png", "trajectories.png"):
        assert (docs / name).stat().st_size > 10_000
    assert "| case1 | exact | 1 |" in out.stdout and "| case1 | none | 1 |" in out.stdout


def test_the_margin_study_replays_trained_policies(tmp_path) -> None:
    run = train(tmp_path, "--algo", "sbx", "--shield", "cbf-qp", "--total-steps", "600")
    assert run.returncode == 0, run.stderr
    rows_path = tmp_path / "study.json"
    out = subprocess.run(
        [
            sys.executable,
            str(REPO / "examples" / "margin_study.py"),
            "--results",
            str(tmp_path),
            "--scenario",
            "case1",
            "--margins",
            "0,0.05",
            "--episodes",
            "4",
            "--num-envs",
            "2",
            "--json",
            str(rows_path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    study = json.loads(rows_path.read_text())
    assert [r["qp_margin"] for r in study] == [0.0, 0.05]
    assert all(r["episodes"] == 4 and r["seeds"] == 1 for r in study)
    assert all(0.0 <= r["satisfied"] <= 1.0 and r["violated"] <= 4 for r in study)
    assert "case1 gamma=0.5 qp_margin=0.05:" in out.stdout
    # Without models it says so, and fails.
    none = subprocess.run(
        [
            sys.executable,
            str(REPO / "examples" / "margin_study.py"),
            "--results",
            str(tmp_path / "empty"),
        ],
        capture_output=True,
        text=True,
    )
    assert none.returncode == 2 and "no case1-cbf-qp-s*/model.zip" in none.stderr
