#!/usr/bin/env python3
"""Scaling of pyshield.distributed on this machine (docs/BENCHMARKS.md, "Ray"): a sharded
rollout and a sweep of short training runs on 1 and 2 Ray workers against one process, and
Ray's overhead per shard. All in one run, so the ratios share the host's phase.

    .venv/bin/python bench/ray_scaling.py [--episodes 40000] [--sweep-steps 1000]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def timed(fn: object) -> float:
    start = time.perf_counter()
    fn()  # type: ignore[operator]
    return time.perf_counter() - start


def rollouts(episodes: int) -> None:
    import pyshield
    import pyshield.distributed as dist
    import ray

    kw = {"shield": "exact", "seed": 0, "policy": "random"}
    one = timed(lambda: pyshield.rollout("case1", episodes=episodes, threads=1, **kw))
    two = timed(lambda: pyshield.rollout("case1", episodes=episodes, threads=2, **kw))
    print(
        f"rollout of {episodes} episodes (case1, exact, random), one process: "
        f"1 thread {one:.2f} s, 2 threads {two:.2f} s ({one / two:.2f}x)"
    )
    for workers in (1, 2):
        ray.shutdown()
        dist.init(num_cpus=workers)
        dist.rollout("case1", 100, shards=workers, **kw)  # workers started, module imported
        t = timed(lambda w=workers: dist.rollout("case1", episodes, shards=2 * w, **kw))
        print(
            f"  Ray, {workers} worker(s), {2 * workers} shards: {t:.2f} s "
            f"({one / t:.2f}x one thread)"
        )
        # Overhead per shard: many shards of one episode against one shard of as many.
        n = 64
        many = timed(lambda: dist.rollout("case1", 64, shards=64, **kw))
        single = timed(lambda: dist.rollout("case1", 64, shards=1, **kw))
        print(
            f"  Ray, {workers} worker(s): {n} shards of 1 episode {many:.3f} s, 1 shard of "
            f"{n} {single:.3f} s: {(many - single) / n * 1e3:.1f} ms per shard "
            f"(x{workers} workers in parallel)"
        )
    ray.shutdown()


def sweeps(steps: int) -> None:
    import pyshield.distributed as dist
    import ray
    from pyshield.distributed import Run

    small = ("--hidden", "32", "32", "--learning-starts", "200", "--num-envs", "4")
    small += ("--checkpoint-every", str(steps), "--reference-rows", "100", "--quiet")
    runs = [
        Run(sc, sh, s, steps, small)
        for sc, sh in [("case1", "exact"), ("case2", "none")]
        for s in (0, 1)
    ]
    script = REPO / "examples" / "train_sac.py"
    out = Path(tempfile.mkdtemp())

    def sequential() -> None:
        for r in runs:
            cmd = [
                sys.executable,
                str(script),
                "--scenario",
                r.scenario,
                "--shield",
                r.shield,
                "--seeds",
                str(r.seed),
                "--total-steps",
                str(r.total_steps),
                "--out",
                str(out / "seq"),
                *r.args,
            ]
            subprocess.run(cmd, check=True, capture_output=True)

    seq = timed(sequential)
    print(f"sweep of {len(runs)} runs of {steps} steps: one after the other {seq:.1f} s")
    for workers in (1, 2):
        ray.shutdown()
        dist.init(num_cpus=workers)
        t = timed(
            lambda w=workers: dist.sweep(runs, out=out / f"ray{w}", script=script, progress=False)
        )
        print(f"  Ray, {workers} worker(s): {t:.1f} s ({seq / t:.2f}x)")
    ray.shutdown()
    shutil.rmtree(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=40_000)
    ap.add_argument("--sweep-steps", type=int, default=1000)
    args = ap.parse_args()
    rollouts(args.episodes)
    sweeps(args.sweep_steps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
