"""A Stable-Baselines3 ``VecEnv`` over the Rust batch (imports Stable-Baselines3; the rest of
pyshield does not).

Stable-Baselines3 expects same-step auto-reset: the step that ends an episode returns the
first observation of the next one, with the last observation in
``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"] = True`` (episodes
end at the horizon only, so a value function should bootstrap from the terminal
observation). Each info also holds the shield's report (``u``, ``executed_action``,
``barrier``, ``slack``, ``intervened``), and at an episode's end ``episode`` (``r``, ``l``,
``t``, as SB3's ``Monitor`` writes, so ``ep_rew_mean`` is logged), ``satisfied``,
``robustness`` and ``episode_stats``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from . import _batch, _spaces
from ._errors import InputError, integer
from ._pyshield import Scenario


class VecEnvAdapter(_batch.BatchBacked, VecEnv):
    """``num_envs`` environments of a scenario as one Stable-Baselines3 ``VecEnv``."""

    def __init__(
        self,
        scenario: str | Scenario = "case1",
        num_envs: int = 1,
        seed: int = 0,
        shield: str = "exact",
        threads: int | None = None,
        shield_params: Mapping[str, float] | None = None,
    ) -> None:
        self._open_batch(scenario, num_envs, seed, shield, threads, shield_params)
        self._run_seed = int(seed)
        self._actions: np.ndarray | None = None
        self._started = np.full(num_envs, time.monotonic())
        self.render_mode = None
        super().__init__(
            int(num_envs), _spaces.observation_space(self.scenario), _spaces.action_space()
        )

    def reset(self) -> np.ndarray:
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
        if seed is not None:
            seed = self._run_seed = integer("seed", seed)
        self._core.reset(seed)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        self._started[:] = time.monotonic()
        return self._core.obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise InputError("step_wait() without step_async(actions)")
        # The actions are used once, whether the step succeeds or not.
        actions, self._actions = self._actions, None
        finished = dict(self._core.step(actions))
        core = self._core
        obs = core.obs.copy()
        rewards = core.rewards.astype(np.float32)
        dones = core.truncated.copy()
        u = core.executed
        # clip(u / u_max, -1, 1) in float32, computed by the batch beside the step.
        executed = core.executed_action.copy()
        barrier, slack, intervened = core.barrier, core.slack, core.intervened
        now = time.monotonic()
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            info: dict[str, Any] = {
                "u": u[i].copy(),
                "executed_action": executed[i],
                "barrier": float(barrier[i]),
                "slack": float(slack[i]),
                "intervened": bool(intervened[i]),
            }
            if dones[i]:
                s = finished[i]
                info["terminal_observation"] = obs[i].copy()
                info["TimeLimit.truncated"] = True
                info["episode"] = {"r": s["return"], "l": s["length"], "t": now - self._started[i]}
                info["satisfied"] = s["satisfied"]
                info["robustness"] = s["robustness"]
                info["episode_stats"] = s
                self._started[i] = now
            infos.append(info)
        if finished:
            core.reset_finished()
            obs = core.obs.copy()
        return obs, rewards, dones, infos

    def close(self) -> None:
        pass

    def _indices(self, indices: VecEnvIndices) -> Sequence[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        method = getattr(self, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
