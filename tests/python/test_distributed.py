"""pyshield.distributed on a local Ray: sharded rollouts equal to one process, a resumable
training sweep, and pyshield without Ray."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

ray = pytest.importorskip("ray")
TIMING = ("steps_per_second", "wall_seconds", "threads")


@pytest.fixture(scope="module")
def local_ray() -> object:
    import pyshield.distributed as dist

    r = dist.init(num_cpus=2)
    yield r
    r.shutdown()


@pytest.mark.parametrize("shield", ["exact", "cbf-qp", "none"])
def test_a_sharded_rollout_equals_one_process(
    shieldsim: Path, local_ray: object, shield: str
) -> None:
    import pyshield.distributed as dist

    # Four threads in one process, four one-thread shards: `threads` agrees too.
    args = ["--episodes", "300", "--seed", "11", "--shield", shield, "--threads", "4", "--json"]
    out = subprocess.run([str(shieldsim), "rollout", *args], capture_output=True, text=True)
    one = json.loads(out.stdout)
    sharded = dist.rollout("case1", 300, shards=4, shield=shield, seed=11)
    assert set(sharded) == set(one)
    timing = ("steps_per_second", "wall_seconds")
    assert {k: v for k, v in sharded.items() if k not in timing} == {
        k: v for k, v in one.items() if k not in timing
    }


def test_shards_merge_exactly_from_the_cli(shieldsim: Path, tmp_path: Path) -> None:
    """`shieldsim merge` of uneven shards is the summary of the whole, and refuses gaps."""
    run = [str(shieldsim), "rollout", "--policy", "goal", "--seed", "2", "--json"]
    whole = json.loads(subprocess.check_output([*run, "--episodes", "97"], text=True))
    lines = [
        subprocess.check_output([*run, "--episodes", str(n), "--first-episode", str(k)], text=True)
        for k, n in [(60, 37), (0, 1), (1, 59)]
    ]
    (tmp_path / "shards.json").write_text("".join(lines))
    merged = json.loads(
        subprocess.check_output([str(shieldsim), "merge", str(tmp_path / "shards.json")], text=True)
    )
    assert {k: v for k, v in merged.items() if k not in TIMING} == {
        k: v for k, v in whole.items() if k not in TIMING
    }
    (tmp_path / "gap.json").write_text(lines[0] + lines[1])
    r = subprocess.run(
        [str(shieldsim), "merge", str(tmp_path / "gap.json")], capture_output=True, text=True
    )
    assert r.returncode == 2 and "ends before episode 1, the next starts at 60" in r.stderr


def test_a_sweep_skips_finished_runs_and_reruns_only_the_unfinished(
    local_ray: object, tmp_path: Path
) -> None:
    pytest.importorskip("sbx")
    from pyshield.distributed import Run, sweep

    small = ("--hidden", "32", "32", "--learning-starts", "200", "--num-envs", "4")
    small += ("--checkpoint-every", "500", "--reference-rows", "100", "--quiet")
    runs = [
        Run(sc, shield, seed, 1200, small)
        for sc, shield in [("case1", "exact"), ("case2", "none")]
        for seed in (0, 1)
    ]
    script = REPO / "examples" / "train_sac.py"
    first = sweep(runs, out=tmp_path, script=script, progress=False)
    assert [r["status"] for r in first] == ["done"] * 4, first
    for r in runs:
        folder = tmp_path / r.name
        assert (folder / "episodes.csv").is_file() and (folder / "actor.safetensors").is_file()
    again = sweep(runs, out=tmp_path, script=script, progress=False)
    assert [r["status"] for r in again] == ["skipped"] * 4
    # An interrupted run: its last checkpoint is at 1000 steps, short of 1200.
    cut = tmp_path / runs[2].name / "progress.json"
    state = json.loads(cut.read_text())
    state.update(done=False, env_steps=1000)
    cut.write_text(json.dumps(state))
    before = {r.name: (tmp_path / r.name / "episodes.csv").stat().st_mtime_ns for r in runs}
    third = sweep(runs, out=tmp_path, script=script, progress=False)
    assert [r["status"] for r in third] == ["skipped", "skipped", "done", "skipped"]
    after = {r.name: (tmp_path / r.name / "episodes.csv").stat().st_mtime_ns for r in runs}
    assert [before[n] == after[n] for n in before] == [True, True, False, True]
    log = (tmp_path / runs[2].name / "train-log.txt").read_text()
    assert "resuming at 1000 steps" in log


def test_pyshield_imports_without_ray() -> None:
    code = (
        "import sys; sys.modules['ray'] = None\n"
        "import pyshield, pyshield.distributed as d\n"
        "assert 'ray' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
        "try:\n    d.init()\nexcept ImportError as e:\n    print(e)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ)
    )
    assert out.returncode == 0, out.stderr
    assert 'pip install "pyshield[ray]"' in out.stdout
