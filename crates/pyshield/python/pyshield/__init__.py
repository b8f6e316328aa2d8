"""Shielded reinforcement learning for Signal Temporal Logic tasks.

* :func:`parse` turns STL text into a :class:`Formula` (offline robustness and satisfaction);
  :class:`OnlineMonitor` judges a trace sample by sample.
* :class:`Shield` filters a learner's actions in a user's own environment so the task holds.
* ``gymnasium.make("pyshield/Case1-v0")`` and ``"pyshield/Case2-v0"`` (or :func:`make_env`)
  are the paper's case studies; :class:`VectorEnv` steps thousands of them in Rust.
* :func:`rollout` runs built-in policies or policy files, as ``shieldsim rollout --json``
  does; :func:`export_policy` writes a trained SBX/Stable-Baselines3 actor as a policy file,
  :func:`load_policy` reads one back as an :class:`Actor`.
* :mod:`pyshield.sb3` adapts :class:`VectorEnv` to Stable-Baselines3 (imported on use only).
* :mod:`pyshield.rtamt` is RTAMT's discrete-time specification API over these monitors:
  ``from pyshield import rtamt`` in place of ``import rtamt`` (docs/rtamt.md).
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium

from ._errors import (
    ExportError,
    InfeasibleStartError,
    InputError,
    ParameterError,
    PolicyFileError,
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
    OBS_LAYOUT,
    POLICIES,
    SHIELD_MODES,
    Actor,
    Formula,
    OnlineMonitor,
    Scenario,
    Shield,
    Verdict,
    __version__,
    merge_summaries,
    parse,
)
from ._pyshield import rollout as _rollout
from .envs import ShieldedEnv, make_env
from .export import export_policy, load_policy
from .vector import VectorEnv


def rollout(
    scenario: str | Scenario = "case1",
    *,
    episodes: int = 1000,
    policy: str | os.PathLike[str] | Actor = "random",
    shield: str = "exact",
    threads: int | None = None,
    seed: int = 0,
    per_episode: bool = False,
    mcap: str | os.PathLike[str] | None = None,
    mcap_episodes: int = 1,
    policy_noise: float = 0.0,
    any_scenario: bool = False,
    first_episode: int = 0,
) -> dict[str, Any]:
    """Runs ``episodes`` episodes of a policy under a shield mode (one of
    :data:`SHIELD_MODES`) and returns the summary ``shieldsim rollout --json`` prints, as a
    dict. ``policy`` is a built-in policy (one of :data:`POLICIES`), a policy file written by
    :func:`export_policy`, or an :class:`Actor`; ``policy_noise`` adds Gaussian noise of that
    standard deviation to each action axis (in fractions of ``u_max``, from the episode's
    random stream, so results stay the same for any thread count). A policy file must have
    been trained on the scenario unless ``any_scenario``. With ``per_episode=True`` the
    summary also holds ``"episodes_stats"``: one dict per episode. With ``mcap``, the first
    ``mcap_episodes`` episodes go to that MCAP file, with the channels of
    ``shieldsim rollout --mcap``. ``first_episode`` runs the episodes ``first_episode ..
    first_episode + episodes`` (a shard: :func:`merge_summaries` adds shards up exactly;
    :func:`pyshield.distributed.rollout` runs them on Ray).

    Ctrl-C stops the run within the running episodes and raises ``KeyboardInterrupt``.
    """
    return _rollout(
        scenario,
        episodes=integer("episodes", episodes, 1, MAX_EPISODES),
        policy=policy if isinstance(policy, Actor) else os.fspath(policy),
        shield=shield,
        threads=None if threads is None else integer("threads", threads, 1, MAX_THREADS),
        seed=integer("seed", seed),
        per_episode=per_episode,
        mcap=None if mcap is None else os.fspath(mcap),
        mcap_episodes=integer("mcap_episodes", mcap_episodes, 1, MAX_EPISODES),
        policy_noise=float(policy_noise),
        any_scenario=bool(any_scenario),
        first_episode=integer("first_episode", first_episode),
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
    "OBS_LAYOUT",
    "POLICIES",
    "SHIELD_MODES",
    "Actor",
    "ExportError",
    "Formula",
    "InfeasibleStartError",
    "InputError",
    "OnlineMonitor",
    "ParameterError",
    "PolicyFileError",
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
    "export_policy",
    "load_policy",
    "make_env",
    "merge_summaries",
    "parse",
    "rollout",
]
