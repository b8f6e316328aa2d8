"""Shielded reinforcement learning for Signal Temporal Logic tasks.

* :func:`parse` turns STL text into a :class:`Formula` (offline robustness and satisfaction);
  :class:`OnlineMonitor` judges a trace sample by sample.
* :class:`Shield` filters a learner's actions in a user's own environment so the task holds.
* ``gymnasium.make("pyshield/Case1-v0")`` and ``"pyshield/Case2-v0"`` (or :func:`make_env`)
  are the paper's case studies; :class:`VectorEnv` steps thousands of them in Rust.
* :func:`rollout` runs built-in policies, as ``shieldsim rollout --json`` does.
* :mod:`pyshield.sb3` adapts :class:`VectorEnv` to Stable-Baselines3 (imported on use only).
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium

from ._errors import (
    InfeasibleStartError,
    InputError,
    ParameterError,
    PyShieldError,
    ScenarioError,
    SolverError,
    SpecError,
    StateError,
    STLError,
    STLSyntaxError,
    integer,
)
from ._pyshield import (
    MAX_EPISODES,
    MAX_THREADS,
    POLICIES,
    SHIELD_MODES,
    Formula,
    OnlineMonitor,
    Scenario,
    Shield,
    Verdict,
    __version__,
    parse,
)
from ._pyshield import rollout as _rollout
from .envs import ShieldedEnv, make_env
from .vector import VectorEnv


def rollout(
    scenario: str | Scenario = "case1",
    *,
    episodes: int = 1000,
    policy: str = "random",
    shield: str = "exact",
    threads: int | None = None,
    seed: int = 0,
    per_episode: bool = False,
    mcap: str | os.PathLike[str] | None = None,
    mcap_episodes: int = 1,
) -> dict[str, Any]:
    """Runs ``episodes`` episodes of a built-in policy (one of :data:`POLICIES`) under a shield
    mode (one of :data:`SHIELD_MODES`) and returns the summary ``shieldsim rollout --json``
    prints, as a dict. With ``per_episode=True`` it also holds ``"episodes_stats"``: one dict
    per episode. With ``mcap``, the first ``mcap_episodes`` episodes go to that MCAP file, with
    the channels of ``shieldsim rollout --mcap``.

    Ctrl-C stops the run within the running episodes and raises ``KeyboardInterrupt``.
    """
    return _rollout(
        scenario,
        episodes=integer("episodes", episodes, 1, MAX_EPISODES),
        policy=policy,
        shield=shield,
        threads=None if threads is None else integer("threads", threads, 1, MAX_THREADS),
        seed=integer("seed", seed),
        per_episode=per_episode,
        mcap=None if mcap is None else os.fspath(mcap),
        mcap_episodes=integer("mcap_episodes", mcap_episodes, 1, MAX_EPISODES),
    )


for _name in ("Case1", "Case2"):
    _id = f"pyshield/{_name}-v0"
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point="pyshield.envs:ShieldedEnv",
            kwargs={"scenario": _name.lower()},
            # The environment truncates at the scenario's horizon itself.
            max_episode_steps=None,
        )

__all__ = [
    "POLICIES",
    "SHIELD_MODES",
    "Formula",
    "InfeasibleStartError",
    "InputError",
    "OnlineMonitor",
    "ParameterError",
    "PyShieldError",
    "STLError",
    "STLSyntaxError",
    "Scenario",
    "ScenarioError",
    "Shield",
    "ShieldedEnv",
    "SolverError",
    "SpecError",
    "StateError",
    "VectorEnv",
    "Verdict",
    "__version__",
    "make_env",
    "parse",
    "rollout",
]
