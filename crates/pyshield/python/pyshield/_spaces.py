"""The observation and action spaces of a scenario (shared by the single and vector envs)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ._pyshield import Scenario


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
