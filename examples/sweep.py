#!/usr/bin/env python3
"""The runs of docs/RESULTS.md as one Ray sweep: configurations x seeds, one training run per
worker CPU, resumable (finished runs are skipped, interrupted ones continue from their last
checkpoint), into the `results/` layout that `examples/plot_results.py` reads.

    .venv/bin/python examples/sweep.py --seeds 0 1 2 3 4 5 6 7 8 9          # local Ray
    .venv/bin/python examples/sweep.py --seeds 0 1 --address auto            # a running cluster
    .venv/bin/python examples/sweep.py --seeds 0 1 2 3 4 5 6 7 8 9 --plan    # runs and time

Needs Ray (`pip install "./crates/pyshield[ray]"`); see docs/cluster.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

# The paper's configurations (docs/RESULTS.md): scenario, shield, environment steps per seed.
CONFIGS = [
    ("case1", "none", 150_000),
    ("case1", "exact", 250_000),
    ("case2", "exact", 150_000),
    ("case1", "cbf-qp", 250_000),
    ("case2", "cbf-qp", 150_000),
]


def measured_seconds_per_step(results: Path) -> float | None:
    """Wall seconds per environment step of the finished runs in `results/`."""
    secs = steps = 0.0
    for p in results.glob("*/progress.json"):
        s = json.loads(p.read_text())
        if s.get("done") and s.get("wall_seconds"):
            secs += s["wall_seconds"]
            steps += s["env_steps"]
    return secs / steps if steps else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--address", default=None, help="a Ray cluster (default: local Ray)")
    ap.add_argument("--cpus-per-run", type=float, default=1)
    ap.add_argument("--gpus-per-run", type=float, default=0)
    ap.add_argument("--plan", action="store_true", help="print the runs and the time; run none")
    ap.add_argument(
        "--steps-scale", type=float, default=1.0, help="multiply every run's steps (short trials)"
    )
    ap.add_argument("train_args", nargs="*", help="after --: more arguments for train_sac.py")
    args = ap.parse_args(argv)
    from pyshield.distributed import Run, sweep

    runs = [
        Run(sc, shield, seed, max(1, int(steps * args.steps_scale)), tuple(args.train_args))
        for seed in args.seeds
        for sc, shield, steps in CONFIGS
    ]
    todo = [r for r in runs if not r.finished(args.out)]
    if args.plan:
        per_step = measured_seconds_per_step(args.out)
        steps = sum(r.total_steps for r in todo)
        print(f"{len(runs)} runs, {len(todo)} unfinished, {steps:,} environment steps to go")
        if per_step:
            hours = steps * per_step / 3600
            print(
                f"at {per_step * 1e3:.2f} ms per step (the finished runs in {args.out}): "
                f"{hours:.1f} run-hours, {hours / 2:.1f} h on 2 CPUs (one run per CPU)"
            )
        return 0
    records = sweep(
        runs,
        out=args.out,
        script=Path(__file__).with_name("train_sac.py"),
        address=args.address,
        cpus_per_run=args.cpus_per_run,
        gpus_per_run=args.gpus_per_run,
    )
    failed = [r for r in records if r["status"] == "failed"]
    for r in failed:
        print(f"{r['run']}: failed (see {args.out}/{r['run']}/train-log.txt)", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
