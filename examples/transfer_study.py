#!/usr/bin/env python3
"""The transfer study of docs/RESULTS.md: every committed actor evaluated by the CLI under
`exact`, `cbf-qp` and `none`. Does a learner trained under the shield keep the task without it?

    .venv/bin/python examples/transfer_study.py --shieldsim target/release/shieldsim \
        --actors results/actors --episodes 10000 --out results/transfer.json --docs docs

Each actor `<scenario>-<shield>-s<seed>.safetensors` runs on the scenario it was trained on
(its metadata), deterministic actions, seeds the training never used (`--seed`). Writes the
summaries as JSON, prints a Markdown table, and draws `docs/transfer.png`.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

MODES = ("exact", "cbf-qp", "none")


def evaluate(shieldsim: Path, actor: Path, mode: str, episodes: int, seed: int) -> dict[str, Any]:
    out = subprocess.run(
        [str(shieldsim), "rollout", "--policy", str(actor), "--scenario", scenario_of(actor)]
        + ["--shield", mode, "--episodes", str(episodes), "--seed", str(seed), "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return dict(json.loads(out))


def scenario_of(actor: Path) -> str:
    import pyshield

    return pyshield.load_policy(actor).scenario


def table(results: dict[str, dict[str, dict[str, Any]]]) -> str:
    lines = [
        "| actor (trained under) | evaluated under | satisfied | violations | mean return | "
        "intervention rate | mean robustness |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for name, by_mode in results.items():
        for mode in MODES:
            s = by_mode[mode]
            lines.append(
                f"| {name} | {mode} | {100 * s['satisfaction_rate']:.2f} % | {s['violations']} | "
                f"{s['mean_return']:.1f} | {s['intervention_rate']:.3f} | "
                f"{s['mean_robustness']:.3f} |"
            )
    return "\n".join(lines)


def plot(results: dict[str, dict[str, dict[str, Any]]], path: Path, episodes: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(results)
    x = np.arange(len(names))
    width = 0.26
    colours = {"exact": "#1b7837", "cbf-qp": "#2166ac", "none": "#b2182b"}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for i, mode in enumerate(MODES):
        sat = [100 * results[n][mode]["satisfaction_rate"] for n in names]
        ret = [results[n][mode]["mean_return"] for n in names]
        bars = axes[0].bar(
            x + (i - 1) * width, sat, width, label=f"evaluated under {mode}", color=colours[mode]
        )
        axes[0].bar_label(bars, fmt="%.0f", fontsize=7, padding=1)
        axes[1].bar(x + (i - 1) * width, ret, width, color=colours[mode])
    axes[0].set_ylabel("episodes satisfying the task (%)")
    axes[0].set_ylim(0, 105)
    axes[1].set_ylabel("mean return")
    for ax in axes:
        ax.set_xticks(x, [n.replace("-s0", "") for n in names], rotation=20)
        ax.set_xlabel("actor: scenario-shield it was trained under")
        ax.grid(axis="y", alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=8)
    fig.suptitle(
        f"Trained actors evaluated with and without the shield ({episodes:,} episodes each)"
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=130)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--shieldsim", type=Path, default=Path("target/release/shieldsim"))
    ap.add_argument("--actors", type=Path, default=Path("results/actors"))
    ap.add_argument("--episodes", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=1_000_000)
    ap.add_argument("--out", type=Path, default=Path("results/transfer.json"))
    ap.add_argument("--docs", type=Path, default=Path("docs"))
    args = ap.parse_args()
    results: dict[str, dict[str, dict[str, Any]]] = {}
    for actor in sorted(args.actors.glob("*.safetensors")):
        results[actor.stem] = {}
        for mode in MODES:
            s = evaluate(args.shieldsim, actor, mode, args.episodes, args.seed)
            results[actor.stem][mode] = s
            print(
                f"{actor.stem} under {mode}: satisfied {s['satisfaction_rate']:.4f}, "
                f"return {s['mean_return']:.1f}, {s['wall_seconds']:.1f} s",
                file=sys.stderr,
                flush=True,
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
    plot(results, args.docs / "transfer.png", args.episodes)
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
