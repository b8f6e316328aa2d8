"""The observation and action spaces of a scenario (shared by the single and vector envs)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from gymnasium import spaces

from ._errors import ParameterError, integer
from ._pyshield import MAX_ENVS, MAX_THREADS, BatchCore, Scenario


def load(scenario: str | Scenario, shield_params: Mapping[str, float] | None = None) -> Scenario:
    """A scenario from a preset name or a file path (a :class:`Scenario` is taken as is), with
    the ``[shield]`` parameters in ``shield_params`` replaced."""
    sc = scenario if isinstance(scenario, Scenario) else Scenario.load(str(scenario))
    if not shield_params:
        return sc
    known = sc.shield_params
    unknown = sorted(set(shield_params) - set(known))
    if unknown:
        raise ParameterError(
            f"shield_params: unknown key {unknown[0]!r}, expected one of {', '.join(known)}"
        )
    values = {}
    for k, v in shield_params.items():
        try:
            values[k] = float(v)
        except (TypeError, ValueError):
            raise ParameterError(f"shield_params[{k!r}]: expected a number, got {v!r}") from None
    return sc.with_shield(**values)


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


def observation_bounds(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Bounds that no observation can leave.

    The agent moves at most ``u_max + d_max`` per step and nothing keeps it in the world, so
    its coordinates lie within the world grown by ``(u_max + d_max) * horizon``; a target moves
    at most ``v_max`` per step; each velocity component is within ``+-v_max``; the time left
    is in ``[0, 1]``.
    """
    (x0, y0), (x1, y1) = scenario.world
    h = scenario.horizon
    reach = (scenario.u_max + scenario.d_max) * h
    low = [x0 - reach, y0 - reach]
    high = [x1 + reach, y1 + reach]
    for t in scenario.targets:
        v = float(t["v_max"])
        # Measured velocities are differences of positions: allow their rounding.
        dv = v * (1 + 1e-9) + 1e-12
        low += [x0 - v * h, y0 - v * h, -dv, -dv]
        high += [x1 + v * h, y1 + v * h, dv, dv]
    low.append(0.0)
    high.append(1.0)
    return np.array(low, dtype=np.float64), np.array(high, dtype=np.float64)


def observation_space(scenario: Scenario) -> spaces.Box:
    """``Box`` of shape ``(3 + 4 * targets,)``: agent ``x, y``; for each target ``x, y, vx, vy``
    (m, m per step); the fraction of the horizon left."""
    low, high = observation_bounds(scenario)
    return spaces.Box(low=low, high=high, dtype=np.float64)


def action_space() -> spaces.Box:
    """``Box(-1, 1, (2,))``: the velocity command as a fraction of ``u_max`` per axis (a command
    outside the unit disc is scaled onto it)."""
    return spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float32)
