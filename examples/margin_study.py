"""Trained SAC policies under the CBF-QP with other shield parameters: violations and return.

Loads the final model of every seed of a `cbf-qp` configuration and runs it, with stochastic
actions as during training, on its scenario with the `[shield]` parameters `qp_margin` and
`gamma` replaced (`shield_params=`), for each value given. Satisfaction is the STL monitor's
verdict, as in training. This is the study behind the CBF-QP margin in `docs/RESULTS.md`:

    .venv/bin/python examples/margin_study.py --results results/qp-margin-0 --scenario case1 \\
        --margins 0,0.01,0.02,0.05 --episodes 320

prints one line per setting and, with `--json FILE`, writes them as a list of objects.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def evaluate(
    model_path: Path,
    scenario: str,
    params: dict[str, float],
    episodes: int,
    num_envs: int,
    seed: int,
    algo: str,
) -> tuple[int, list[float]]:
    """Violated episodes and every episode's return of one model, the scenario's shield
    parameters replaced by `params`."""
    from pyshield.sb3 import VecEnvAdapter

    if algo == "sbx":
        from sbx import SAC
    else:
        from stable_baselines3 import SAC
    env = VecEnvAdapter(
        scenario, num_envs=num_envs, seed=seed, shield="cbf-qp", shield_params=params
    )
    model = SAC.load(model_path, env=env)
    obs = env.reset()
    running = np.zeros(num_envs)
    returns: list[float] = []
    violated = 0
    while len(returns) < episodes:
        action, _ = model.predict(obs, deterministic=False)
        obs, reward, done, infos = env.step(action)
        running += reward
        for i in np.flatnonzero(done):
            if len(returns) == episodes:
                break
            violated += not infos[i]["satisfied"]
            returns.append(float(running[i]))
            running[i] = 0.0
    env.close()
    return violated, returns


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--results",
        type=Path,
        default=ROOT / "results",
        help="folder with <scenario>-cbf-qp-s<seed>/model.zip",
    )
    ap.add_argument("--scenario", default="case1", help="preset name or scenario file")
    ap.add_argument("--margins", default="0,0.01,0.02,0.05", help="qp_margin values (m)")
    ap.add_argument("--gammas", default="0.5", help="gamma values (per step)")
    ap.add_argument("--episodes", type=int, default=320, help="episodes per seed and setting")
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--algo", default="sbx", choices=["sbx", "sb3"])
    ap.add_argument("--json", type=Path, help="also write the rows here")
    args = ap.parse_args(argv)

    name = Path(args.scenario).stem  # the run folders are named as train_sac.py names them
    models = sorted(args.results.glob(f"{name}-cbf-qp-s*/model.zip"))
    if not models:
        print(f"no {name}-cbf-qp-s*/model.zip under {args.results}", file=sys.stderr)
        return 2
    rows = []
    for gamma in (float(g) for g in args.gammas.split(",")):
        for margin in (float(m) for m in args.margins.split(",")):
            params = {"gamma": gamma, "qp_margin": margin}
            violated, returns = 0, []
            for k, model in enumerate(models):
                v, r = evaluate(
                    model, args.scenario, params, args.episodes, args.num_envs, 777 + k, args.algo
                )
                violated += v
                returns += r
            row = {
                "scenario": name,
                "gamma": gamma,
                "qp_margin": margin,
                "seeds": len(models),
                "episodes": len(returns),
                "violated": violated,
                "satisfied": 1.0 - violated / len(returns),
                "mean_return": float(np.mean(returns)),
            }
            rows.append(row)
            print(
                f"{name} gamma={gamma} qp_margin={margin}: "
                f"{violated} of {len(returns)} violated "
                f"({100 * row['satisfied']:.2f} % satisfied), "
                f"mean return {row['mean_return']:.1f}",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
