#!/usr/bin/env python3
"""Soft Actor-Critic under the STL shield, on the paper's case studies (Sec. VI).

    .venv/bin/python examples/train_sac.py --scenario case1 --shield exact --seeds 0 1 2
    .venv/bin/python examples/train_sac.py --scenario case1 --shield none --seeds 0  # no shield
    .venv/bin/python examples/train_sac.py --scenario case2 --shield cbf-qp --total-steps 200000

What it does, as the paper's Algorithm 1:

* The learner is SAC with the paper's networks (actor and both critics: 4 hidden layers of 256),
  from SBX (`sbx-rl`, JAX; the default, about twice as fast on a CPU) or Stable-Baselines3
  (`--algo sb3`, PyTorch).
* The environments are `pyshield.sb3.VecEnvAdapter`: `--num-envs` copies stepped in Rust, each
  episode starting from a random feasible state, the shield (`exact`, `cbf-qp`, or `none` for
  the unconstrained learner) correcting every action.
* The replay buffer stores the **executed** action `u_rl + u_cbf` (Alg. 1 line 15), in action
  units; `--store policy` stores the policy's own action instead.
* Every finished episode is logged to `<out>/<scenario>-<shield>-s<seed>/episodes.csv`: the
  environment steps so far, return, the STL monitor's verdict and robustness on the real
  trajectory, the largest lateness of a visit, the intervention rate, the least barrier value
  and the total slack.
* The final actor of every run is written to `<out>/<scenario>-<shield>-s<seed>/actor.safetensors`
  by `pyshield.export_policy`, with `--reference-rows` observations and the learner's actions on
  them (the file checks itself against them); `shieldsim rollout --policy FILE` evaluates it.
* Runs are resumable: every `--checkpoint-every` steps the model, its replay buffer and the
  progress are saved to the run's folder, and a rerun of the same command continues from
  there (the episode in progress at the interruption is dropped from the log).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

FIELDS = [
    "env_steps",
    "episode",
    "return",
    "satisfied",
    "robustness",
    "max_lateness",
    "intervention_rate",
    "min_barrier",
    "total_slack",
    "wall_seconds",
]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description="SAC under the STL shield (pyshield).")
    ap.add_argument("--scenario", default="case1", help="case1, case2 or a scenario file")
    ap.add_argument("--shield", default="exact", choices=["exact", "cbf-qp", "none"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--total-steps", type=int, default=150_000, help="environment steps per seed")
    ap.add_argument("--num-envs", type=int, default=8, help="environments per update")
    ap.add_argument("--gradient-steps", type=int, default=1, help="updates per vector step")
    ap.add_argument("--learning-starts", type=int, default=2_000)
    ap.add_argument("--batch-size", type=int, default=256)
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--algo", default="sbx", choices=["sbx", "sb3"])
    ap.add_argument(
        "--store",
        default="executed",
        choices=["executed", "policy"],
        help="the action the replay buffer stores",
    )
    ap.add_argument("--hidden", type=int, nargs="+", default=[256, 256, 256, 256])
    ap.add_argument("--threads", type=int, default=1, help="Rust threads stepping the envs")
    ap.add_argument("--checkpoint-every", type=int, default=25_000)
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint")
    ap.add_argument(
        "--reference-rows",
        type=int,
        default=10_000,
        help="observations kept in the exported actor with the learner's actions on them",
    )
    ap.add_argument("--quiet", action="store_true")
    return ap.parse_args(argv)


def sac_class(algo: str, store: str):
    """The SAC class of `algo`, storing `store` actions in the replay buffer."""
    if algo == "sbx":
        from sbx import SAC as Base
    else:
        from stable_baselines3 import SAC as Base

    class ShieldedSAC(Base):  # type: ignore[misc, valid-type]
        """SAC whose replay buffer holds the executed action u_rl + u_cbf (Alg. 1 line 15)."""

        def _store_transition(self, replay_buffer, buffer_action, new_obs, reward, dones, infos):
            if store == "executed":
                # The action space is [-1, 1]^2, so the buffer's scaled action is the action.
                buffer_action = np.stack([info["executed_action"] for info in infos])
            super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    return ShieldedSAC


class EpisodeLog:
    """Appends one CSV row per finished episode, flushed at once (a run may be cut anywhere)."""

    def __init__(self, path: Path, start_episode: int, elapsed: float) -> None:
        new = not path.exists()
        self.file = path.open("a", newline="")
        self.writer = csv.DictWriter(self.file, fieldnames=FIELDS)
        if new:
            self.writer.writeheader()
        self.episodes = start_episode
        self.start = time.monotonic() - elapsed

    def elapsed(self) -> float:
        return time.monotonic() - self.start

    def write(self, env_steps: int, info: dict[str, Any]) -> dict[str, Any]:
        s = info["episode_stats"]
        row = {
            "env_steps": env_steps,
            "episode": self.episodes,
            "return": s["return"],
            "satisfied": int(s["satisfied"]),
            "robustness": s["robustness"],
            "max_lateness": s["max_lateness"],
            "intervention_rate": s["intervention_rate"],
            "min_barrier": s["min_barrier"],
            "total_slack": s["total_slack"],
            "wall_seconds": round(self.elapsed(), 3),
        }
        self.writer.writerow(row)
        self.file.flush()
        self.episodes += 1
        return row


def run_seed(args: argparse.Namespace, seed: int) -> Path:
    from pyshield.sb3 import VecEnvAdapter
    from stable_baselines3.common.callbacks import BaseCallback

    name = Path(args.scenario).stem
    folder = args.out / f"{name}-{args.shield}-s{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    state_path, model_path = folder / "progress.json", folder / "model.zip"
    buffer_path = folder / "replay_buffer.pkl"
    log_path = folder / "episodes.csv"
    if args.fresh:
        for p in (state_path, model_path, buffer_path, log_path):
            p.unlink(missing_ok=True)
    state = (
        json.loads(state_path.read_text())
        if state_path.exists()
        else {
            "env_steps": 0,
            "episodes": 0,
            "wall_seconds": 0.0,
            "resumes": 0,
            "done": False,
        }
    )
    if state["env_steps"] >= args.total_steps:
        print(f"{folder}: already done ({state['env_steps']} steps)", file=sys.stderr)
        if not (folder / "actor.safetensors").exists() and model_path.exists():
            export_actor(args, sac_class(args.algo, args.store).load(model_path), folder, seed)
        return folder
    if log_path.exists() and state["episodes"] == 0 and not model_path.exists():
        log_path.unlink()  # a run cut before its first checkpoint starts over
    # A resumed run draws new episodes: its environments get another seed.
    env = VecEnvAdapter(
        args.scenario,
        num_envs=args.num_envs,
        seed=seed * 1000 + state["resumes"],
        shield=args.shield,
        threads=args.threads,
    )
    SAC = sac_class(args.algo, args.store)
    if model_path.exists() and state["env_steps"] > 0:
        model = SAC.load(model_path, env=env)
        if buffer_path.exists():
            model.load_replay_buffer(buffer_path)
        else:
            # No buffer to resume with: collect `learning_starts` fresh steps before updating.
            model.learning_starts = state["env_steps"] + args.learning_starts
        state["resumes"] += 1
        # Rows written after the checkpoint belong to steps the model no longer has.
        with log_path.open() as f:
            rows = [r for r in csv.DictReader(f) if int(r["env_steps"]) <= state["env_steps"]]
        with log_path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=FIELDS)
            w.writeheader()
            w.writerows(rows)
        state["episodes"] = len(rows)
        print(f"{folder}: resuming at {state['env_steps']} steps", file=sys.stderr)
    else:
        arch = list(args.hidden)
        model = SAC(
            "MlpPolicy",
            env,
            learning_starts=args.learning_starts,
            batch_size=args.batch_size,
            gamma=args.gamma,
            train_freq=1,
            gradient_steps=args.gradient_steps,
            policy_kwargs={"net_arch": {"pi": arch, "qf": arch}},
            seed=seed,
            verbose=0,
        )
    log = EpisodeLog(log_path, state["episodes"], state["wall_seconds"])

    class Callback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next_checkpoint = state["env_steps"] + args.checkpoint_every
            self.recent: list[dict[str, Any]] = []

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                if done:
                    self.recent.append(log.write(self.num_timesteps, info))
            if self.num_timesteps >= self.next_checkpoint:
                self.checkpoint()
                self.next_checkpoint += args.checkpoint_every
            return True

        def checkpoint(self) -> None:
            self.model.save(model_path)
            self.model.save_replay_buffer(buffer_path)
            state.update(
                env_steps=int(self.num_timesteps), episodes=log.episodes, wall_seconds=log.elapsed()
            )
            state_path.write_text(json.dumps(state))
            if not args.quiet and self.recent:
                ret = np.mean([r["return"] for r in self.recent])
                sat = np.mean([r["satisfied"] for r in self.recent])
                print(
                    f"{folder.name}: {self.num_timesteps} steps, {log.episodes} episodes, "
                    f"mean return {ret:.1f}, satisfied {sat:.3f}, {log.elapsed():.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
            self.recent = []

    callback = Callback()
    remaining = args.total_steps - state["env_steps"]
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=callback,
            reset_num_timesteps=state["env_steps"] == 0,
            progress_bar=False,
        )
    callback.checkpoint()
    state["done"] = True
    state_path.write_text(json.dumps(state))
    export_actor(args, model, folder, seed)
    # The model and replay buffer stay: `--total-steps` larger than before extends the run.
    return folder


def export_actor(args: argparse.Namespace, model: Any, folder: Path, seed: int) -> Path:
    """The final actor as a policy file, with reference observations met under the run's
    shield (a seed the training never used)."""
    import pyshield

    path = folder / "actor.safetensors"
    actor = pyshield.export_policy(
        model,
        path,
        scenario=args.scenario,
        reference=args.reference_rows,
        shield=args.shield,
        seed=10_000 + seed,
    )
    err = actor.reference_error()
    print(f"{path}: {actor!r}, largest difference from the learner {err}", file=sys.stderr)
    return path


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.algo == "sbx":
        # One core per run: runs go in parallel, and XLA's thread pool would fight them.
        os.environ.setdefault(
            "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
        )
        os.environ.setdefault("JAX_PLATFORMS", "cpu")
    else:
        import torch

        torch.set_num_threads(1)
    for seed in args.seeds:
        folder = run_seed(args, seed)
        print(f"{folder}/episodes.csv", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
