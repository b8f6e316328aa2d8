#!/usr/bin/env python3
"""Env-steps per second of `pyshield.VectorEnv.step` against the Rust batched loop, and of a
plain Gymnasium `SyncVectorEnv` over a pure-Python version of the same environment.

Set up and run (from the repository root, after `./scripts/test.sh` has made `.venv` with the
wheel installed, or `pip install ./crates/pyshield gymnasium`):

    cargo build --release -p sim --bin shieldsim
    .venv/bin/python bench/python_vector_env.py                  # N = 1, 64, 4096, 65536
    .venv/bin/python bench/python_vector_env.py --envs 4096 --shield cbf-qp --json /tmp/v.json

With `--in-process STEPS`, the Rust loop runs inside this process instead, on a batch
identical to `VectorEnv`'s (same seed and actions), one step of each in turn (no `shieldsim`):

    .venv/bin/python bench/python_vector_env.py --envs 4096 --in-process 600 --repeats 3

Otherwise three loops, at each N, in one run and interleaved (the machine's speed drifts):

* **rust**: `shieldsim batch --envs N` steps N environments in lockstep inside one Rust
  process (the same `Batch::step` with the same info buffers `VectorEnv` asks for), actions
  from a pool of 16 random batches drawn before timing.
* **pyshield**: `pyshield.VectorEnv(N, shield=...)`, `step(actions)` from Python with actions
  from a pool of 16 random batches; everything `step` returns (copies of the observations,
  rewards, flags and the info arrays) is built each step, as a learner receives it.
* **python**: `gymnasium.vector.SyncVectorEnv` over N copies of `PyCase1Env` below: case 1 in
  pure Python and numpy without a shield (no shield exists in pure Python; the shield is
  most of the Rust step's cost, so this comparison favours the Python loop).

Each loop runs one untimed warm-up step, then steps for at least `--seconds` (and at least
`--min-steps` steps); the rate is env-steps / wall seconds of the timed steps.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import pyshield

REPO = Path(__file__).resolve().parents[1]


class PyCase1Env(gym.Env):
    """Case 1 in pure Python (no shield): the agent, the disturbance, the two shuttling
    chargers, the reward and the observation of `pyshield`'s Case1-v0."""

    U_MAX, D_MAX, H = 0.2, 0.04, 300
    ENDS = [((1.0, 1.5), (9.0, 1.5)), ((8.5, 9.0), (8.5, 1.0))]

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(-100.0, 100.0, (11,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.t = 0
        self.x = np.zeros(2)

    def centre(self, k: int, t: int) -> tuple[float, float]:
        (ax, ay), (bx, by) = self.ENDS[k]
        length = math.hypot(bx - ax, by - ay)
        s = (0.03 * t) % (2 * length)
        s = s if s <= length else 2 * length - s
        return ax + (bx - ax) * s / length, ay + (by - ay) * s / length

    def obs(self) -> np.ndarray:
        out = [self.x[0], self.x[1]]
        for k in range(2):
            cx, cy = self.centre(k, self.t)
            px, py = self.centre(k, max(self.t - 1, 0))
            out += [cx, cy, cx - px, cy - py]
        out.append((self.H - self.t) / self.H)
        return np.array(out)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        while True:
            p = self.np_random.uniform(-1, 1, 2)
            if p @ p <= 1:
                break
        self.x = np.array([1.0, 1.5]) + 3.0 * p
        self.t = 0
        return self.obs(), {}

    def step(self, action):
        u = np.asarray(action, dtype=np.float64) * self.U_MAX
        n = math.hypot(u[0], u[1])
        if n > self.U_MAX:
            u *= self.U_MAX / n
        while True:
            d = self.np_random.uniform(-1, 1, 2)
            if d @ d <= 1:
                break
        self.x = self.x + u + self.D_MAX * d
        self.t += 1
        dist = math.hypot(self.x[0] - 2.0, self.x[1] - 8.0) - 1.0
        reward = 1.0 if dist <= 0 else -0.01 * dist
        return self.obs(), reward, False, self.t >= self.H, {}


def timed(step, seconds: float, min_steps: int) -> tuple[int, float]:
    step(0)  # warm-up
    k, start = 0, time.perf_counter()
    while True:
        step(k + 1)
        k += 1
        wall = time.perf_counter() - start
        if k >= min_steps and wall >= seconds:
            return k, wall


def rust_rate(shieldsim: str, n: int, shield: str, threads: int, seconds: float, min_steps: int) -> float:
    # Aim at the same duration as the Python loops: a probe run sizes the timed one.
    probe = json.loads(
        subprocess.run(
            [shieldsim, "batch", "--envs", str(n), "--steps", "3", "--shield", shield,
             "--threads", str(threads), "--json"],
            capture_output=True, text=True, check=True,
        ).stdout
    )
    per_step = probe["wall_seconds"] / 3
    steps = max(min_steps, int(seconds / max(per_step, 1e-9)))
    out = json.loads(
        subprocess.run(
            [shieldsim, "batch", "--envs", str(n), "--steps", str(steps), "--shield", shield,
             "--threads", str(threads), "--json"],
            capture_output=True, text=True, check=True,
        ).stdout
    )
    return out["env_steps_per_second"]


def pyshield_rate(n: int, shield: str, threads: int, seconds: float, min_steps: int) -> float:
    venv = pyshield.VectorEnv("case1", num_envs=n, seed=0, shield=shield, threads=threads)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    pool = [rng.uniform(-1, 1, size=(n, 2)).astype(np.float32) for _ in range(16)]
    steps, wall = timed(lambda k: venv.step(pool[k % 16]), seconds, min_steps)
    return n * steps / wall


def in_process(
    n: int, shield: str, threads: int, steps: int, keep_obs: bool = False
) -> dict[str, float]:
    """The Rust loop and `VectorEnv.step` in this one process on two identical batches (same
    scenario, seed and actions, so the same trajectories, episode ends and resets at the same
    steps), one step of each in turn for `steps` turns: the Rust loop through
    `BatchCore._time_rust_loop` (what `shieldsim batch` runs, with the GIL released; its own
    wall time of the step), then `step` from Python, timed around the call. Alternating single
    steps puts both under the same minute of the host, whose speed drifts by more than the
    gap being measured.

    With `keep_obs`, the loop holds each step's observations until the next step has returned,
    as a learner does (Stable-Baselines3 keeps them as `_last_obs`): with `copy=True` that step
    cannot write into them, so the observations alternate between two arrays (one of them out
    of cache), while the arrays the loop dropped are written again in place."""
    make = lambda: pyshield.VectorEnv("case1", num_envs=n, seed=0, shield=shield, threads=threads)  # noqa: E731
    rust_env, venv = make(), make()
    rust_env.reset(seed=0)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    pool = [rng.uniform(-1, 1, size=(n, 2)).astype(np.float32) for _ in range(16)]
    rust, python = [], []
    held: list[np.ndarray] = []  # what the loop keeps of a step until the next returns
    for k in range(steps + 1):
        actions = pool[k % 16]
        r = rust_env.core._time_rust_loop([actions], 1)
        start = time.perf_counter()
        obs = venv.step(actions)[0]
        p = time.perf_counter() - start
        held[:] = [obs] if keep_obs else []
        del obs
        if k > 0:  # step 0 warms both up
            rust.append(r)
            python.append(p)
    med = statistics.median
    return {"envs": n, "steps": steps, "keep_obs": keep_obs, "rust_median_us": med(rust) * 1e6,
            "pyshield_median_us": med(python) * 1e6, "ratio_of_medians": med(rust) / med(python),
            "ratio_of_sums": sum(rust) / sum(python)}


def python_rate(n: int, seconds: float, min_steps: int) -> float:
    venv = gym.vector.SyncVectorEnv([PyCase1Env for _ in range(n)])
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    pool = [rng.uniform(-1, 1, size=(n, 2)).astype(np.float32) for _ in range(16)]
    steps, wall = timed(lambda k: venv.step(pool[k % 16]), seconds, min_steps)
    return n * steps / wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 64, 4096, 65536])
    ap.add_argument("--shield", default="exact", choices=["exact", "cbf-qp", "none"])
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seconds", type=float, default=2.0, help="time per loop and N")
    ap.add_argument("--min-steps", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3, help="interleaved rounds; the best is kept")
    ap.add_argument("--no-python", action="store_true", help="skip the pure-Python SyncVectorEnv")
    ap.add_argument("--shieldsim", default=str(REPO / "target" / "release" / "shieldsim"))
    ap.add_argument("--json", type=Path, help="also write the results here")
    ap.add_argument("--in-process", type=int, metavar="STEPS",
                    help="instead: at each N, the Rust loop and VectorEnv.step in this process, "
                         "one step each in turn for STEPS turns (--repeats runs)")
    ap.add_argument("--keep-obs", action="store_true",
                    help="with --in-process: hold each step's observations until the next "
                         "step returns, as a learner does")
    args = ap.parse_args()
    if args.in_process:
        for n in args.envs:
            for _ in range(args.repeats):
                r = in_process(n, args.shield, args.threads, args.in_process, args.keep_obs)
                print(json.dumps(r), file=sys.stderr, flush=True)
                kept = ", observations kept a step" if args.keep_obs else ""
                print(f"envs {n}, shield {args.shield}, {args.threads} threads{kept}, {r['steps']} "
                      f"alternating steps: Rust loop {r['rust_median_us']:.0f} us, VectorEnv.step "
                      f"{r['pyshield_median_us']:.0f} us per step (medians); VectorEnv.step runs "
                      f"at {r['ratio_of_medians']:.3f} of the Rust loop's speed "
                      f"({r['ratio_of_sums']:.3f} by the sums)")
        return 0
    if not Path(args.shieldsim).is_file():
        print(f"error: {args.shieldsim} not found: cargo build --release -p sim --bin shieldsim",
              file=sys.stderr)
        return 2

    rows = []
    for n in args.envs:
        best = {"rust": 0.0, "pyshield": 0.0, "python": 0.0}
        for _ in range(args.repeats):
            best["rust"] = max(best["rust"], rust_rate(args.shieldsim, n, args.shield, args.threads,
                                                       args.seconds, args.min_steps))
            best["pyshield"] = max(best["pyshield"], pyshield_rate(n, args.shield, args.threads,
                                                                   args.seconds, args.min_steps))
            if not args.no_python:
                best["python"] = max(best["python"], python_rate(n, args.seconds, args.min_steps))
        row = {"envs": n, **best, "pyshield_over_rust": best["pyshield"] / best["rust"]}
        if not args.no_python:
            row["pyshield_over_python"] = best["pyshield"] / best["python"]
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)

    print(f"\nshield {args.shield}, {args.threads} threads, best of {args.repeats} interleaved rounds; "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}, gymnasium {gym.__version__}\n")
    print("| envs | Rust batch loop | `pyshield.VectorEnv.step` | ratio | pure-Python `SyncVectorEnv` (no shield) |")
    print("|---:|---:|---:|---:|---:|")
    for r in rows:
        py = "—" if args.no_python else f"{r['python']:.3g}"
        print(f"| {r['envs']} | {r['rust']:.3g} | {r['pyshield']:.3g} | {r['pyshield_over_rust']:.2f} | {py} |")
    if args.json:
        args.json.write_text(json.dumps({"shield": args.shield, "threads": args.threads, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
