"""Past one process with Ray: sharded rollouts and training sweeps (``docs/cluster.md``).

* :func:`rollout` splits a rollout into contiguous ranges of episodes, runs each as a Ray
  task (``pyshield.rollout(first_episode=K, ...)``), and merges their summaries exactly
  (:func:`pyshield.merge_summaries`: counts and exact sums added, no mean of means), so the
  result equals the one-process ``pyshield.rollout`` of the same seed and episodes in every
  key but the timing.
* :func:`sweep` runs training configurations x seeds (one ``examples/train_sac.py`` run per
  task), skipping finished runs and resuming interrupted ones, into the ``results/`` layout
  that ``examples/plot_results.py`` reads.

Ray is an optional dependency (``pip install "pyshield[ray]"``); ``import pyshield`` never
imports it. By default a local Ray is started in the process with the machine's CPUs; give
``address=`` (or set ``RAY_ADDRESS``) to use a running cluster.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._errors import ParameterError, integer
from ._pyshield import MAX_EPISODES, POLICIES, Actor, Scenario, merge_summaries

INSTALL = 'pyshield.distributed needs Ray: pip install "pyshield[ray]" (or pip install ray)'


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ImportError(INSTALL) from None
    return ray


def init(address: str | None = None, num_cpus: int | None = None) -> Any:
    """Connects to Ray once: to ``address`` (or ``$RAY_ADDRESS``) if given, else a local Ray
    started in this process with ``num_cpus`` CPUs (default: all). Returns the module."""
    ray = _ray()
    if not ray.is_initialized():
        address = address or os.environ.get("RAY_ADDRESS")
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=num_cpus, **kwargs)
    return ray


def _scenario_spec(scenario: str | os.PathLike[str] | Scenario) -> tuple[str, str | None]:
    """(name or origin, TOML text for files): what a worker rebuilds the scenario from."""
    if isinstance(scenario, Scenario):
        raise ParameterError(
            "scenario: give a preset name or a file path (a Scenario object cannot be sent to "
            "Ray workers; its file can)"
        )
    name = os.fspath(scenario)
    if name in Scenario.presets():
        return name, None
    path = Path(name)
    Scenario.load(name)  # the driver reports a bad file, not a worker
    return name, path.read_text()


def _load(spec: tuple[str, str | None]) -> Scenario | str:
    name, text = spec
    if text is None:
        return name
    return Scenario.from_toml(text, origin=name, name=Path(name).stem)


def _shards(first: int, episodes: int, shards: int) -> list[tuple[int, int]]:
    """``shards`` contiguous ranges ``(first_episode, episodes)`` covering the episodes."""
    base, extra = divmod(episodes, shards)
    out, k = [], first
    for i in range(shards):
        n = base + (1 if i < extra else 0)
        if n:
            out.append((k, n))
        k += n
    return out


def _run_shard(
    spec: tuple[str, str | None], policy: str | Actor, first: int, n: int, kwargs: dict[str, Any]
) -> dict[str, Any]:
    import pyshield

    return pyshield.rollout(_load(spec), episodes=n, first_episode=first, policy=policy, **kwargs)


def rollout(
    scenario: str | os.PathLike[str] = "case1",
    episodes: int = 1000,
    *,
    shards: int | None = None,
    address: str | None = None,
    policy: str | os.PathLike[str] | Actor = "random",
    shield: str = "exact",
    seed: int = 0,
    first_episode: int = 0,
    policy_noise: float = 0.0,
    any_scenario: bool = False,
    threads_per_shard: int = 1,
    progress: bool = False,
) -> dict[str, Any]:
    """Runs ``episodes`` episodes as ``shards`` Ray tasks (default: one per CPU Ray sees) and
    returns the same dict as :func:`pyshield.rollout`, with ``wall_seconds`` measured here and
    ``threads`` the total over the shards. A policy file is read once and sent to the
    workers through Ray's object store. ``progress`` prints each finished shard to stderr."""
    episodes = integer("episodes", episodes, 1, MAX_EPISODES)
    first_episode = integer("first_episode", first_episode)
    threads_per_shard = integer("threads_per_shard", threads_per_shard, 1, 256)
    ray = init(address)
    if shards is None:
        shards = max(1, int(ray.cluster_resources().get("CPU", 1) // threads_per_shard))
    shards = integer("shards", shards, 1, episodes)
    spec = _scenario_spec(scenario)
    actor: str | Actor
    if isinstance(policy, Actor):
        actor = policy
    else:
        name = os.fspath(policy)
        actor = name if name in POLICIES else Actor.load(name)
    kwargs = {
        "shield": shield,
        "seed": integer("seed", seed),
        "policy_noise": float(policy_noise),
        "any_scenario": bool(any_scenario),
        "threads": threads_per_shard,
    }
    task = ray.remote(num_cpus=threads_per_shard)(_run_shard)
    policy_ref = ray.put(actor)
    start = time.monotonic()
    pending = [
        task.remote(spec, policy_ref, k, n, kwargs)
        for k, n in _shards(first_episode, episodes, shards)
    ]
    total, parts = len(pending), []
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        parts.extend(ray.get(done))
        if progress:
            print(f"rollout: {len(parts)}/{total} shards", file=sys.stderr, flush=True)
    merged = merge_summaries(parts)
    merged["wall_seconds"] = time.monotonic() - start
    merged["steps_per_second"] = merged["steps"] / merged["wall_seconds"]
    return merged


@dataclass(frozen=True)
class Run:
    """One training run of a sweep: ``examples/train_sac.py`` with these arguments."""

    scenario: str
    shield: str
    seed: int
    total_steps: int
    args: tuple[str, ...] = field(default_factory=tuple)

    @property
    def name(self) -> str:
        return f"{Path(self.scenario).stem}-{self.shield}-s{self.seed}"

    def finished(self, out: Path) -> bool:
        """Whether ``out`` holds this run, finished (``progress.json`` says so)."""
        p = out / self.name / "progress.json"
        try:
            state = json.loads(p.read_text())
        except (OSError, ValueError):
            return False
        return bool(state.get("done")) and int(state.get("env_steps", 0)) >= self.total_steps


def _train(script: str, run: Run, out: str, cwd: str, env: dict[str, str]) -> dict[str, Any]:
    folder = Path(out) / run.name
    folder.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, script, "--scenario", run.scenario, "--shield", run.shield]
    cmd += ["--seeds", str(run.seed), "--total-steps", str(run.total_steps), "--out", out]
    cmd += list(run.args)
    start = time.monotonic()
    with (folder / "train-log.txt").open("a") as log:
        rc = subprocess.run(
            cmd, cwd=cwd, stdout=log, stderr=log, env={**os.environ, **env}
        ).returncode
    return {"run": run.name, "returncode": rc, "seconds": time.monotonic() - start}


def sweep(
    runs: Sequence[Run],
    *,
    out: str | os.PathLike[str] = "results",
    script: str | os.PathLike[str] = "examples/train_sac.py",
    address: str | None = None,
    cpus_per_run: float = 1,
    gpus_per_run: float = 0,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Runs every unfinished run of ``runs`` as a Ray task (``cpus_per_run`` CPUs and
    ``gpus_per_run`` GPUs each) and returns one record per run: ``run``, ``status``
    (``skipped`` if it was already finished, ``done``, or ``failed``), ``returncode`` and
    ``seconds``. A run cut short (Ctrl-C, a lost worker) resumes from its last checkpoint on
    the next call; the training script's output goes to ``<out>/<run>/train-log.txt``.

    The script and ``out`` are paths on the workers' file system: on one machine they are
    this checkout; on a cluster, a shared folder or the same checkout on every node
    (``docs/cluster.md``)."""
    ray = init(address)
    out_path = Path(out).resolve()
    script_path = Path(script).resolve()
    if not script_path.is_file():
        raise ParameterError(f"script: no such file {script_path}")
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise ParameterError("runs: two runs have the same scenario, shield and seed")
    records: list[dict[str, Any]] = []
    todo = []
    for r in runs:
        if r.finished(out_path):
            records.append({"run": r.name, "status": "skipped", "returncode": 0, "seconds": 0.0})
        else:
            todo.append(r)
    # One thread per run for XLA and PyTorch: Ray gives each task its CPUs.
    env = {
        "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
        "OMP_NUM_THREADS": str(max(1, int(cpus_per_run))),
    }
    task = ray.remote(num_cpus=cpus_per_run, num_gpus=gpus_per_run)(_train)
    pending = {
        task.remote(str(script_path), r, str(out_path), str(script_path.parent.parent), env): r
        for r in todo
    }
    total = len(runs)
    if progress:
        print(
            f"sweep: {total} runs, {total - len(todo)} already finished, {len(todo)} to run",
            file=sys.stderr,
            flush=True,
        )
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        run = pending.pop(done[0])
        rec = ray.get(done[0])
        rec["status"] = "done" if rec["returncode"] == 0 and run.finished(out_path) else "failed"
        records.append(rec)
        if progress:
            finished = sum(1 for r in records if r["status"] != "failed")
            print(
                f"sweep: {finished}/{total} runs finished ({rec['run']} {rec['status']} in "
                f"{rec['seconds']:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    order = {n: i for i, n in enumerate(names)}
    return sorted(records, key=lambda r: order[r["run"]])
