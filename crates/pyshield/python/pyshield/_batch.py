"""The Rust batch behind the vector environments (Gymnasium's and Stable-Baselines3's)."""

from __future__ import annotations

from collections.abc import Mapping

from ._errors import integer
from ._pyshield import MAX_ENVS, MAX_THREADS, BatchCore, Scenario
from ._scenario import load


class BatchBacked:
    """What the Gymnasium and the Stable-Baselines3 vector environments share: the scenario,
    the shield mode and the Rust batch behind them, which takes actions in ``[-1, 1]`` as
    fractions of ``u_max``."""

    scenario: Scenario
    shield: str
    u_max: float
    _core: BatchCore

    def _open_batch(
        self,
        scenario: str | Scenario,
        num_envs: int,
        seed: int,
        shield: str,
        threads: int | None,
        shield_params: Mapping[str, float] | None,
    ) -> None:
        self.scenario = load(scenario, shield_params)
        self.shield = shield
        self.u_max = self.scenario.u_max
        self._core = BatchCore(
            self.scenario,
            integer("num_envs", num_envs, 1, MAX_ENVS),
            shield=shield,
            seed=integer("seed", seed),
            threads=None if threads is None else integer("threads", threads, 1, MAX_THREADS),
            action_scale=self.u_max,
        )

    @property
    def core(self) -> BatchCore:
        """The Rust batch (its buffers, ``reset_finished``, ``episode``)."""
        return self._core
