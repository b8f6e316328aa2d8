#!/usr/bin/env python3
"""Figures and tables from the training logs of `examples/train_sac.py`.

    .venv/bin/python examples/plot_results.py --results results --docs docs

Writes into `--docs`:

* `learning_curves.png`: episodic return against environment steps, mean over seeds with a
  two-standard-deviation band (the style of the paper's Fig. 3): the unconstrained learner
  against case 1 and case 2, one panel per shield mode.
* `satisfaction.png`: the STL satisfaction rate over every training episode of every seed,
  per configuration, beside the paper's 99.56 % (case 1) and 95.2 % (case 2).
* `trajectories.png`: one late training episode per case, replayed with the final policy of
  seed 0: the world, the goal, the moving regions' tracks and the agent's path.

and prints a Markdown table of the numbers (`--table FILE` also writes it).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

PAPER = {"case1": 0.9956, "case2": 0.952}
COLOURS = {"none": "tab:orange", "case1": "tab:blue", "case2": "tab:green"}
# Regions in the trajectory pictures: none red (the agent) or green (the goal).
REGION_COLOURS = ["tab:blue", "tab:purple", "tab:brown", "tab:olive", "tab:cyan"]


def load(results: Path) -> dict[tuple[str, str], dict[int, dict[str, np.ndarray]]]:
    """{(scenario, shield): {seed: columns}} from `<results>/<scenario>-<shield>-s<seed>/`."""
    runs: dict[tuple[str, str], dict[int, dict[str, np.ndarray]]] = defaultdict(dict)
    for path in sorted(results.glob("*-s*/episodes.csv")):
        stem, seed = path.parent.name.rsplit("-s", 1)
        scenario, shield = stem.split("-", 1)
        with path.open() as f:
            rows = list(csv.DictReader(f))
        if not rows:
            continue
        cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
        runs[(scenario, shield)][int(seed)] = cols
    return runs


def curve(
    seeds: dict[int, dict[str, np.ndarray]], bins: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and standard deviation over seeds of each seed's mean return per step bin."""
    top = min(s["env_steps"].max() for s in seeds.values())
    edges = np.linspace(0, top, bins + 1)
    per_seed = []
    for s in seeds.values():
        idx = np.digitize(s["env_steps"], edges[1:-1])
        means = np.array(
            [s["return"][idx == b].mean() if (idx == b).any() else np.nan for b in range(bins)]
        )
        per_seed.append(means)
    m = np.array(per_seed)
    centres = 0.5 * (edges[1:] + edges[:-1])
    keep = ~np.isnan(m).all(axis=0)  # bins in which no seed finished an episode
    m, centres = m[:, keep], centres[keep]
    return centres, np.nanmean(m, axis=0), np.nanstd(m, axis=0)


def summary(runs) -> list[dict]:
    rows = []
    for (scenario, shield), seeds in sorted(runs.items()):
        sat = np.concatenate([s["satisfied"] for s in seeds.values()])
        first, previous, last = [], [], []
        for s in seeds.values():
            n = len(s["return"])
            k = max(n // 10, 1)
            first.append(s["return"][:k].mean())
            # The plateau check: the tenth before the last.
            previous.append(s["return"][-2 * k : -k].mean())
            last.append(s["return"][-k:].mean())
        wall = sum(s["wall_seconds"].max() for s in seeds.values())
        rows.append(
            {
                "scenario": scenario,
                "shield": shield,
                "seeds": len(seeds),
                "episodes": int(sat.size),
                "violations": int(sat.size - sat.sum()),
                "satisfaction": float(sat.mean()),
                "steps_per_seed": int(min(s["env_steps"].max() for s in seeds.values())),
                "return_first_10pct": float(np.mean(first)),
                "return_last_10pct": float(np.mean(last)),
                "return_last_10pct_std": float(np.std(last)),
                "max_lateness": int(max(s["max_lateness"].max() for s in seeds.values())),
                "wall_seconds": float(wall),
                "return_previous_10pct": float(np.mean(previous)),
                "env_steps_total": int(sum(s["env_steps"].max() for s in seeds.values())),
            }
        )
    return rows


def plateau_table(rows: list[dict], num_envs: int) -> str:
    """The last tenth of each run against the tenth before it, and the wall time per SAC
    update (one update per vector step of `num_envs` environments, environment steps
    included)."""
    out = [
        "| configuration | previous tenth | last tenth | ms per update |",
        "|---|---:|---:|---:|",
    ]
    for r in rows:
        ms = 1000 * r["wall_seconds"] / (r["env_steps_total"] / num_envs)
        out.append(
            f"| {r['scenario']}-{r['shield']} | {r['return_previous_10pct']:.1f} | "
            f"{r['return_last_10pct']:.1f} | {ms:.0f} |"
        )
    return "\n".join(out)


def table(rows: list[dict]) -> str:
    out = [
        "| scenario | shield | seeds | steps/seed | episodes | satisfied | paper | violations | "
        "max lateness | return, first 10 % | return, last 10 % (± std over seeds) | "
        "wall (s, all seeds) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        paper = f"{100 * PAPER[r['scenario']]:.2f} %" if r["shield"] == "cbf-qp" else "—"
        out.append(
            f"| {r['scenario']} | {r['shield']} | {r['seeds']} | {r['steps_per_seed']} | "
            f"{r['episodes']} | {100 * r['satisfaction']:.2f} % | {paper} | {r['violations']} | "
            f"{r['max_lateness']} | {r['return_first_10pct']:.1f} | "
            f"{r['return_last_10pct']:.1f} ± {r['return_last_10pct_std']:.1f} | "
            f"{r['wall_seconds']:.0f} |"
        )
    return "\n".join(out)


def plot_curves(plt, runs, docs: Path, bins: int) -> Path:
    modes = [m for m in ("exact", "cbf-qp") if any(k[1] == m for k in runs)]
    fig, axes = plt.subplots(
        1, max(len(modes), 1), figsize=(6.2 * max(len(modes), 1), 4.2), sharey=True, squeeze=False
    )
    for ax, mode in zip(axes[0], modes):
        series = [
            ("unconstrained", ("case1", "none"), COLOURS["none"]),
            (f"case 1 ({mode})", ("case1", mode), COLOURS["case1"]),
            (f"case 2 ({mode})", ("case2", mode), COLOURS["case2"]),
        ]
        for label, key, colour in series:
            if key not in runs:
                continue
            x, m, s = curve(runs[key], bins)
            ax.plot(x, m, color=colour, label=f"{label}, {len(runs[key])} seeds")
            ax.fill_between(x, m - 2 * s, m + 2 * s, color=colour, alpha=0.2, linewidth=0)
        ax.set_title(f"SAC, shield '{mode}' (band: ±2 std over seeds)")
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
        ax.legend(loc="center right", fontsize=9)
    axes[0][0].set_ylabel("episodic return")
    fig.tight_layout()
    path = docs / "learning_curves.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_satisfaction(plt, rows: list[dict], docs: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    labels = [f"{r['scenario']}\n{r['shield']}" for r in rows]
    values = [100 * r["satisfaction"] for r in rows]
    colours = [COLOURS["none"] if r["shield"] == "none" else COLOURS[r["scenario"]] for r in rows]
    bars = ax.bar(labels, values, color=colours)
    for b, v in zip(bars, values):
        ax.text(b.get_x() + b.get_width() / 2, v + 1, f"{v:.2f} %", ha="center", fontsize=8)
    for scenario, p in PAPER.items():
        ax.axhline(
            100 * p,
            color=COLOURS[scenario],
            linestyle="--",
            linewidth=1,
            label=f"paper, {scenario}: {100 * p:.2f} %",
        )
    ax.set_ylim(0, 108)
    ax.set_ylabel("episodes satisfying the STL task (%)")
    ax.set_title("STL satisfaction over every training episode (judged by the monitor)")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    path = docs / "satisfaction.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def replay(results: Path, scenario: str, shield: str, algo: str):
    """One episode of the final policy of seed 0 (deterministic actions), with the tracks."""
    import pyshield

    model_path = results / f"{scenario}-{shield}-s0" / "model.zip"
    if not model_path.exists():
        return None
    if algo == "sbx":
        from sbx import SAC
    else:
        from stable_baselines3 import SAC
    model = SAC.load(model_path)
    env = pyshield.make_env(scenario, shield=shield)
    obs, _ = env.reset(seed=12345)
    centres = [env._core.centres()]
    while True:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, _, truncated, info = env.step(action)
        centres.append(env._core.centres())
        if truncated:
            break
    return env.scenario, env._core.agent_trace(), np.array(centres), info


def plot_trajectories(plt, results: Path, docs: Path, algo: str) -> Path | None:
    cases = [c for c in ("case1", "case2") if (results / f"{c}-exact-s0" / "model.zip").exists()]
    if not cases:
        return None
    fig, axes = plt.subplots(1, len(cases), figsize=(5.2 * len(cases), 5.2), squeeze=False)
    for ax, case in zip(axes[0], cases):
        scenario, agent, centres, info = replay(results, case, "exact", algo)
        (x0, y0), (x1, y1) = scenario.world
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="0.5"))
        (gx, gy), gr = scenario.goal
        ax.add_patch(plt.Circle((gx, gy), gr, color="tab:green", alpha=0.3, label="goal"))
        for k, t in enumerate(scenario.targets):
            colour = REGION_COLOURS[k % len(REGION_COLOURS)]
            track = centres[:, k]
            ax.plot(track[:, 0], track[:, 1], color=colour, linewidth=1, alpha=0.7)
            r = t.get("radius", 0.5)
            for j in range(0, len(track), 60):
                ax.add_patch(plt.Circle(track[j], r, color=colour, alpha=0.15))
            ax.add_patch(plt.Circle(track[-1], r, color=colour, alpha=0.5, label=t["name"]))
        ax.plot(agent[:, 0], agent[:, 1], color="tab:red", linewidth=1.2, label="agent")
        ax.plot(*agent[0], "o", color="tab:red", markersize=4)
        ax.set_aspect("equal")
        ax.set_xlim(min(x0, agent[:, 0].min()) - 0.3, max(x1, agent[:, 0].max()) + 0.3)
        ax.set_ylim(min(y0, agent[:, 1].min()) - 0.3, max(y1, agent[:, 1].max()) + 0.3)
        verdict = "satisfied" if info["satisfied"] else "violated"
        ax.set_title(
            f"{case}, exact shield, final policy: {verdict} "
            f"(robustness {info['robustness']:.3f}), return {info['episode_stats']['return']:.0f}",
            fontsize=9,
        )
        ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    path = docs / "trajectories.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description="Plots of the shielded SAC runs.")
    ap.add_argument("--results", type=Path, default=Path("results"))
    ap.add_argument("--docs", type=Path, default=Path("docs"))
    ap.add_argument("--bins", type=int, default=40)
    ap.add_argument("--algo", default="sbx", choices=["sbx", "sb3"])
    ap.add_argument("--table", type=Path, help="also write the Markdown table here")
    ap.add_argument("--json", type=Path, help="also write the numbers here")
    ap.add_argument(
        "--num-envs",
        type=int,
        default=8,
        help="environments per SAC update in the runs (for the time per update)",
    )
    args = ap.parse_args()
    runs = load(args.results)
    if not runs:
        print(f"no episodes.csv under {args.results}", file=sys.stderr)
        return 2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    args.docs.mkdir(parents=True, exist_ok=True)
    rows = summary(runs)
    written = [
        plot_curves(plt, runs, args.docs, args.bins),
        plot_satisfaction(plt, rows, args.docs),
    ]
    traj = plot_trajectories(plt, args.results, args.docs, args.algo)
    if traj:
        written.append(traj)
    text = table(rows) + "\n\n" + plateau_table(rows, args.num_envs)
    print(text)
    if args.table:
        args.table.write_text(text + "\n")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    for p in written:
        print(p, file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
