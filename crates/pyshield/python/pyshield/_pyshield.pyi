"""Type stubs of the native module ``pyshield._pyshield`` (checked by ``mypy.stubtest``)."""

from collections.abc import Mapping, Sequence
from typing import Any, final

import numpy as np
import numpy.typing as npt

__version__: str
MAX_THREADS: int
MAX_EPISODES: int
MAX_ENVS: int
EPISODE_KEYS: tuple[str, ...]
SHIELD_MODES: tuple[str, ...]
POLICIES: tuple[str, ...]
OBS_LAYOUT: str

__all__ = [
    "EPISODE_KEYS",
    "OBS_LAYOUT",
    "POLICIES",
    "SHIELD_MODES",
    "MAX_ENVS",
    "MAX_EPISODES",
    "MAX_THREADS",
    "Actor",
    "BatchCore",
    "Env",
    "Formula",
    "OnlineMonitor",
    "Scenario",
    "Shield",
    "Verdict",
    "parse",
    "merge_summaries",
    "rollout",
    "__version__",
]

_Signals = Mapping[str, npt.ArrayLike] | npt.ArrayLike

def parse(
    text: str,
    *,
    sampling_period: float | None = None,
    unit: str | None = None,
    rtamt: bool = False,
) -> Formula: ...

@final
class Formula:
    def __new__(cls, text: str) -> Formula: ...
    @property
    def horizon(self) -> int: ...
    @property
    def past_horizon(self) -> int | None: ...
    @property
    def signals(self) -> list[str]: ...
    @property
    def bounded_future(self) -> bool: ...
    def pastify(self) -> Formula: ...
    def dense_robustness(
        self, signals: Mapping[str, tuple[Sequence[float], Sequence[float]]], *, unit: float = 1.0
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    @property
    def text(self) -> str: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    def robustness(
        self, signals: _Signals, *, names: Sequence[str] | None = None, truncate: bool = False
    ) -> npt.NDArray[np.float64]: ...
    def _time_robustness(
        self,
        signals: _Signals,
        *,
        names: Sequence[str] | None = None,
        truncate: bool = False,
        repeats: int = 30,
    ) -> float: ...
    def satisfied(
        self, signals: _Signals, *, names: Sequence[str] | None = None, truncate: bool = False
    ) -> npt.NDArray[np.bool_]: ...
    def robustness_at(
        self,
        signals: _Signals,
        t: int,
        *,
        names: Sequence[str] | None = None,
        truncate: bool = False,
    ) -> float: ...
    def satisfied_at(
        self,
        signals: _Signals,
        t: int,
        *,
        names: Sequence[str] | None = None,
        truncate: bool = False,
    ) -> bool: ...

@final
class Verdict:
    @property
    def t(self) -> int: ...
    @property
    def robustness(self) -> float: ...
    @property
    def satisfied(self) -> bool: ...

@final
class OnlineMonitor:
    def __new__(cls, formula: Formula | str, names: Sequence[str]) -> OnlineMonitor: ...
    @property
    def samples(self) -> int: ...
    def push(self, sample: npt.ArrayLike) -> list[Verdict]: ...
    def finish(self) -> list[Verdict]: ...

@final
class Shield:
    def __new__(
        cls,
        spec: Formula | str,
        regions: Mapping[str, Mapping[str, Any]],
        *,
        u_max: float,
        d_max: float,
        mode: str = "exact",
        gamma: float = 0.5,
        k_slack: float = 1e4,
        solver: str = "closed-form",
        margin: float | None = None,
        qp_margin: float = 0.0,
        guarantee: str = "proven",
        origin: tuple[float, float] | None = None,
    ) -> Shield: ...
    @property
    def region_names(self) -> list[str]: ...
    @property
    def mode(self) -> str: ...
    @property
    def guarantee(self) -> str: ...
    @property
    def limitations(self) -> list[str]: ...
    @property
    def tasks(self) -> list[str]: ...
    @property
    def plan(self) -> list[dict[str, Any]]: ...
    def reset(self, agent_xy: npt.ArrayLike, targets: npt.ArrayLike, t: int = 0) -> float: ...
    def barrier(self, agent_xy: npt.ArrayLike) -> float: ...
    def filter(
        self,
        agent_xy: npt.ArrayLike,
        u_rl: npt.ArrayLike,
        targets_xy: npt.ArrayLike,
        targets_vel: npt.ArrayLike,
        t: int,
    ) -> tuple[npt.NDArray[np.float64], dict[str, Any]]: ...

@final
class Scenario:
    @staticmethod
    def load(name_or_path: str) -> Scenario: ...
    @staticmethod
    def from_toml(text: str, origin: str = "<string>", name: str = "custom") -> Scenario: ...
    @staticmethod
    def presets() -> list[str]: ...
    @property
    def name(self) -> str: ...
    @property
    def horizon(self) -> int: ...
    @property
    def spec(self) -> str: ...
    @property
    def u_max(self) -> float: ...
    @property
    def d_max(self) -> float: ...
    @property
    def world(self) -> tuple[tuple[float, float], tuple[float, float]]: ...
    @property
    def goal(self) -> tuple[tuple[float, float], float]: ...
    @property
    def reward_terms(self) -> tuple[float, float]: ...
    @property
    def target_names(self) -> list[str]: ...
    @property
    def targets(self) -> list[dict[str, Any]]: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def shield_params(self) -> dict[str, float]: ...
    def with_shield(
        self,
        *,
        gamma: float | None = None,
        k_slack: float | None = None,
        margin: float | None = None,
        qp_margin: float | None = None,
    ) -> Scenario: ...

@final
class Env:
    def __new__(
        cls, scenario: Scenario, shield: str = "exact", record_mcap: str | None = None
    ) -> Env: ...
    def close(self) -> None: ...
    def reset(self, seed: int, episode: int) -> npt.NDArray[np.float64]: ...
    def step(
        self, u: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], float, bool, dict[str, Any]]: ...
    def observation(self) -> npt.NDArray[np.float64]: ...
    @property
    def t(self) -> int: ...
    @property
    def barrier(self) -> float: ...
    def agent_trace(self) -> npt.NDArray[np.float64]: ...
    def centres(self) -> npt.NDArray[np.float64]: ...

@final
class BatchCore:
    def __new__(
        cls,
        scenario: Scenario,
        num_envs: int,
        *,
        shield: str = "exact",
        seed: int = 0,
        threads: int | None = None,
        action_scale: float = 1.0,
    ) -> BatchCore: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def obs(self) -> npt.NDArray[np.float64]: ...
    @property
    def rewards(self) -> npt.NDArray[np.float64]: ...
    @property
    def terminated(self) -> npt.NDArray[np.bool_]: ...
    @property
    def truncated(self) -> npt.NDArray[np.bool_]: ...
    @property
    def executed(self) -> npt.NDArray[np.float64]: ...
    @property
    def u_cbf(self) -> npt.NDArray[np.float64]: ...
    @property
    def barrier(self) -> npt.NDArray[np.float64]: ...
    @property
    def slack(self) -> npt.NDArray[np.float64]: ...
    @property
    def intervened(self) -> npt.NDArray[np.bool_]: ...
    def reset(self, seed: int | None = None, *, fresh: bool = False) -> None: ...
    def step(self, actions: npt.ArrayLike) -> list[tuple[int, dict[str, Any]]]: ...
    def step_vector(
        self, actions: npt.ArrayLike, *, fresh: bool = False
    ) -> tuple[npt.NDArray[np.bool_], dict[str, npt.NDArray[Any]]] | None: ...
    def step_gym(
        self, actions: npt.ArrayLike, *, fresh: bool = False
    ) -> tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        dict[str, Any],
    ]: ...
    @property
    def executed_action(self) -> npt.NDArray[np.float32]: ...
    def reset_finished(self) -> int: ...
    def _time_rust_loop(self, pool: list[npt.ArrayLike], steps: int) -> float: ...
    def episode(self, index: int) -> int: ...

def rollout(
    scenario: Scenario | str | None = None,
    *,
    episodes: int = 1000,
    policy: str | Actor | None = None,
    shield: str = "exact",
    threads: int | None = None,
    seed: int = 0,
    per_episode: bool = False,
    mcap: str | None = None,
    mcap_episodes: int = 1,
    policy_noise: float = 0.0,
    any_scenario: bool = False,
    first_episode: int = 0,
) -> dict[str, Any]: ...
def merge_summaries(parts: Sequence[Mapping[str, Any]]) -> dict[str, Any]: ...

@final
class Actor:
    @staticmethod
    def load(path: str) -> Actor: ...
    @staticmethod
    def from_layers(
        weights: Sequence[npt.ArrayLike],
        biases: Sequence[npt.ArrayLike],
        metadata: Mapping[str, str],
        reference_obs: npt.ArrayLike | None = None,
        reference_actions: npt.ArrayLike | None = None,
    ) -> Actor: ...
    def save(self, path: str) -> None: ...
    @staticmethod
    def from_bytes(data: bytes, name: str | None = None) -> Actor: ...
    def to_bytes(self) -> bytes: ...
    def __reduce__(self) -> tuple[Any, tuple[bytes, str]]: ...
    @property
    def name(self) -> str: ...
    def act(self, obs: npt.ArrayLike) -> npt.NDArray[np.float32]: ...
    def reference_error(self, rows: int | None = None) -> tuple[float, int] | None: ...
    def reference(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
    @property
    def metadata(self) -> dict[str, str]: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def sizes(self) -> list[int]: ...
    @property
    def scenario(self) -> str: ...
