"""The Gymnasium environment of a scenario, with the shield in the loop."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from . import _scenario, _spaces
from ._errors import InputError, integer
from ._pyshield import Env as _Env
from ._pyshield import Scenario
from .render import draw


class ShieldedEnv(gym.Env[np.ndarray, np.ndarray]):
    """One episode after another of a scenario, the shield filtering every action.

    * **Observation** (``float64``, shape ``(3 + 4 * targets,)``): agent ``x, y``; for each
      target, in the scenario's order, its centre ``x, y`` and velocity ``vx, vy`` (m per
      step) measured over the last step; the fraction of the horizon left.
    * **Action** (``float32``, shape ``(2,)`` in ``[-1, 1]``): the learner's velocity command
      ``u_rl`` as a fraction of ``u_max``. The shield replaces it by the closest safe command.
    * **Reward**: the scenario's: ``+inside`` per step in the goal, ``-distance_weight`` per
      metre outside it.
    * **End**: ``truncated`` at the scenario's horizon; never ``terminated``.
    * **info** of every step: ``u`` (the executed action, m per step), ``u_rl``, ``u_cbf``
      (``u - u_rl`` before clipping), ``executed_action`` (``u`` in action units, for replay
      buffers), ``barrier``, ``slack``, ``intervened``, ``feasible``, ``deadline``, ``event``,
      ``hits``; at the last step also ``satisfied`` and ``robustness`` (the STL monitor's
      verdict on the real trajectory) and ``episode_stats``.

    ``reset(seed=s)`` starts episode 0 of the run seeded with ``s``; each later ``reset()``
    starts the next episode of that run, so a seed fixes every episode after it.

    ``shield_params`` replaces parameters of the scenario's ``[shield]`` table (``gamma``,
    ``k_slack``, ``margin``, ``qp_margin``), e.g. ``{"qp_margin": 0.0}`` for the paper's
    CBF-QP as written.

    ``record_mcap`` writes every episode that reaches its horizon to that MCAP file, with the
    channels of ``shieldsim rollout --mcap`` (Foxglove opens it); ``close()`` finishes the file.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        scenario: str | Scenario = "case1",
        shield: str = "exact",
        render_mode: str | None = None,
        render_size: int = 512,
        shield_params: Mapping[str, float] | None = None,
        record_mcap: str | os.PathLike[str] | None = None,
    ) -> None:
        self.scenario = _scenario.load(scenario, shield_params)
        self.shield = shield
        mcap = None if record_mcap is None else os.fspath(record_mcap)
        self._core = _Env(self.scenario, shield, record_mcap=mcap)
        self.u_max = self.scenario.u_max
        self.observation_space = _spaces.observation_space(self.scenario)
        self.action_space = _spaces.action_space()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(
                f"render_mode {render_mode!r}: expected one of "
                f"{self.metadata['render_modes']} or None"
            )
        self.render_mode = render_mode
        # An image of a few pixels already shows nothing; 16384 is far past any video size.
        self.render_size = integer("render_size", render_size, 16, 16384)
        self._seed: int | None = None
        self._episode = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            seed = integer("seed", seed)
        super().reset(seed=seed)
        if seed is not None:
            self._seed, self._episode = seed, 0
        elif self._seed is None:
            # Unseeded: draw the run's seed from the (entropy-seeded) generator.
            self._seed, self._episode = int(self.np_random.integers(0, 2**63)), 0
        else:
            self._episode += 1
        obs = self._core.reset(self._seed, self._episode)
        return obs, {"barrier": self._core.barrier, "episode_index": self._episode}

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise InputError(f"action: expected two numbers, got {action!r} ({e})") from None
        if a.shape != (2,):
            raise InputError(f"action: expected an array of shape (2,), got shape {a.shape}")
        obs, reward, truncated, info = self._core.step(a * self.u_max)
        info["executed_action"] = np.clip(info["u"] / self.u_max, -1.0, 1.0).astype(np.float32)
        return obs, float(reward), False, bool(truncated), info

    def close(self) -> None:
        """Finishes the MCAP log, if one is being written."""
        self._core.close()
        super().close()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return draw(self.scenario, self._core.centres(), self._core.agent_trace(), self.render_size)


def make_env(
    scenario: str | Scenario = "case1",
    shield: str = "exact",
    render_mode: str | None = None,
    **kwargs: Any,
) -> ShieldedEnv:
    """A :class:`ShieldedEnv` of a preset name or a TOML scenario file."""
    return ShieldedEnv(scenario, shield=shield, render_mode=render_mode, **kwargs)
