"""Many environments of one scenario stepped together in Rust: a Gymnasium ``VectorEnv``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _batch, _pyshield, _spaces
from ._errors import InputError, integer
from ._pyshield import Scenario

#: Per-episode statistics reported when an episode ends (keys of ``info["episode_stats"]``),
#: as the native module names them.
EPISODE_KEYS: tuple[str, ...] = _pyshield.EPISODE_KEYS


class VectorEnv(_batch.BatchBacked, gym.vector.VectorEnv):
    """``num_envs`` environments of a scenario, stepped in Rust on ``threads`` threads with the
    GIL released.

    Spaces, rewards and the meaning of actions are those of :class:`pyshield.ShieldedEnv`.
    Environment ``i`` runs its episodes ``0, 1, ...`` on the RNG streams ``(seed, i,
    episode)``: results are bit-identical for any ``threads``.

    Auto-reset is ``AutoresetMode.NEXT_STEP``: the step that ends an episode returns
    ``truncated[i] = True`` with the episode's last observation; the next step ignores that
    environment's action and returns the first observation of its next episode, with reward
    0.

    ``info`` holds, as arrays over the environments (each with its ``_key`` mask, one
    read-only all-true array shared by every step): ``u`` (executed actions, m per step),
    ``u_cbf``, ``executed_action`` (``u`` in action units), ``barrier``, ``slack`` and
    ``intervened``; where an episode ended, ``satisfied``, ``robustness`` and
    ``episode_stats`` (a dict of arrays, keys in ``EPISODE_KEYS``).

    ``step`` reads a C-ordered float32 or float64 array of actions in place, with the GIL
    released: another thread must not write it until ``step`` returns.

    Rust writes every result into buffers it owns. With ``copy=True`` (the default) each call
    returns arrays that no later call writes (the same as copies, without the copying): each
    array is one Python holds no reference to any more, weak ones included, and that is still
    writeable (the last step's if it was dropped, else the step before last's) or a new one;
    with ``copy=False`` it returns one set of buffers, which the next call overwrites.
    ``shield_params`` replaces ``[shield]`` parameters, as for :class:`pyshield.ShieldedEnv`.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        scenario: str | Scenario = "case1",
        num_envs: int = 1,
        seed: int = 0,
        shield: str = "exact",
        threads: int | None = None,
        copy: bool = True,
        shield_params: Mapping[str, float] | None = None,
    ) -> None:
        self._open_batch(scenario, num_envs, seed, shield, threads, shield_params)
        self.copy = copy
        self.num_envs = self._core.num_envs
        self.single_observation_space = _spaces.observation_space(self.scenario)
        self.single_action_space = _spaces.action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if isinstance(seed, (list, tuple)):
            raise InputError(
                "seed: give one int (environment i then uses the streams (seed, i, episode)) "
                "or None, not a list"
            )
        if seed is not None:
            seed = integer("seed", seed)
            super().reset(seed=seed)
        self._core.reset(None if seed is None else integer("seed", seed), fresh=self.copy)
        return self._core.obs, {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        # Rust steps the batch and builds the whole result, info dict included.
        return self._core.step_gym(actions, fresh=self.copy)

    def close_extras(self, **kwargs: Any) -> None:
        pass
