#!/usr/bin/env python3
"""An exported actor evaluated by the CLI against the same actor in a Python loop over
`pyshield.VectorEnv`, as a ratio measured in one run (docs/BENCHMARKS.md, "Trained actors").

    .venv/bin/python bench/policy_throughput.py --shieldsim target/release/shieldsim \
        --policy results/actors/case1-exact-s0.safetensors

Each round runs, one after the other on the same threads:
  * `shieldsim rollout --policy FILE --shield exact --threads T --episodes ENVS` (its own
    steps per second: the timed part of the run, without process start and file loading);
  * a Python loop of `STEPS` steps over `VectorEnv(num_envs=ENVS, threads=T)` whose actions
    come from the actor written as numpy matrix products (float32, BLAS on T threads);
  * the same loop with the actions from `pyshield.Actor.act` (the Rust forward pass).
The ratios are taken round by round, so that a slow phase of the host hits both sides.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable


def numpy_actor(path: Path) -> Callable[..., object]:
    """The actor of a policy file as numpy code: the layers read straight from the file."""
    import numpy as np

    raw = path.read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    meta = header.pop("__metadata__")
    data = raw[8 + n :]

    def tensor(name: str) -> np.ndarray:
        info = header[name]
        a, b = info["data_offsets"]
        return np.frombuffer(data[a:b], dtype="<f4").reshape(info["shape"])

    layers = len(json.loads(meta["sizes"])) - 1
    ws = [np.ascontiguousarray(tensor(f"layer.{i}.weight").T) for i in range(layers)]
    bs = [tensor(f"layer.{i}.bias") for i in range(layers)]
    relu = meta["activation"] == "relu"
    assert meta["output"] == "tanh"

    def act(obs: np.ndarray) -> np.ndarray:
        x = obs.astype(np.float32)
        for i, (w, b) in enumerate(zip(ws, bs)):
            x = x @ w + b
            if i < layers - 1:
                x = np.maximum(x, 0.0) if relu else np.tanh(x)
        return np.tanh(x)

    return act


def python_loop(
    scenario: str, act: Callable[..., object], envs: int, steps: int, threads: int
) -> float:
    import numpy as np
    import pyshield

    env = pyshield.VectorEnv(scenario, num_envs=envs, seed=0, shield="exact", threads=threads)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.asarray(act(obs), dtype=np.float64))  # warm-up
    start = time.perf_counter()
    for _ in range(steps):
        obs, *_ = env.step(np.asarray(act(obs), dtype=np.float64))
    wall = time.perf_counter() - start
    env.close()
    return envs * steps / wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--shieldsim", type=Path, default=Path("target/release/shieldsim"))
    ap.add_argument("--policy", type=Path, required=True)
    ap.add_argument("--envs", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    # numpy's BLAS on as many threads as the Rust side.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", str(args.threads))
    import pyshield

    actor = pyshield.load_policy(args.policy)
    scenario = actor.scenario
    np_act = numpy_actor(args.policy)
    rows = []
    for r in range(args.rounds):
        out = subprocess.run(
            [str(args.shieldsim), "rollout", "--policy", str(args.policy), "--shield", "exact"]
            + ["--threads", str(args.threads), "--episodes", str(args.envs), "--json"]
            + ["--scenario", scenario],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        cli = json.loads(out)["steps_per_second"]
        py_np = python_loop(scenario, np_act, args.envs, args.steps, args.threads)
        py_rs = python_loop(scenario, actor.act, args.envs, args.steps, args.threads)
        rows.append((cli, py_np, py_rs))
        print(
            f"round {r}: CLI {cli:.4g} steps/s, Python+numpy {py_np:.4g} ({cli / py_np:.2f}x), "
            f"Python+Actor.act {py_rs:.4g} ({cli / py_rs:.2f}x)",
            flush=True,
        )
    med = statistics.median
    print(
        f"median of {args.rounds} rounds ({actor!r}, {args.envs} envs, {args.threads} threads): "
        f"CLI / Python+numpy = {med(c / n for c, n, _ in rows):.2f}x, "
        f"CLI / Python+Actor.act = {med(c / a for c, _, a in rows):.2f}x"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
