"""Trained actors out of a learner and into a policy file that Rust runs.

:func:`export_policy` takes the deterministic actor of an SBX or Stable-Baselines3 model
(SAC, TD3, DDPG with an MLP actor; PPO with an MLP policy) and writes it as a ``safetensors``
file with the metadata ``shieldsim rollout --policy FILE`` and :func:`pyshield.rollout` check:
the scenario, the observation layout and size, the action bounds, the activation, the layer
sizes, the library and its version. The file also keeps observations with the learner's own
actions on them, and the exported network is checked against them before the file is
written: a network this code would run differently is refused, not saved. The format, key by
key: ``docs/policies.md``.

Neither SBX (JAX) nor Stable-Baselines3 (PyTorch) is imported here: the model passed in
brings its own.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from ._errors import ExportError
from ._pyshield import Actor, Scenario

# The largest difference from the learner's action that an exported file may show.
TOLERANCE = 1e-5
_OFF_POLICY = ("SAC", "TD3", "DDPG")
_SUPPORTED = "SAC, TD3, DDPG (SBX or Stable-Baselines3) and PPO (Stable-Baselines3)"


def load_policy(path: str | os.PathLike[str]) -> Actor:
    """Reads a policy file (checking its reference rows): ``actor.act(obs)`` gives the
    deterministic actions, as ``shieldsim rollout --policy`` runs them."""
    return Actor.load(os.fspath(path))


def _library(model: Any) -> tuple[str, str, str]:
    """(library, its version, the algorithm) of an SBX or Stable-Baselines3 model."""
    for cls in type(model).__mro__:
        root = cls.__module__.split(".")[0]
        if root in ("sbx", "stable_baselines3"):
            lib = __import__(root)
            name = "sbx" if root == "sbx" else "stable-baselines3"
            return name, str(getattr(lib, "__version__", "unknown")), cls.__name__
    raise ExportError(
        f"export_policy: {type(model).__name__} is not an SBX or Stable-Baselines3 model "
        f"(supported: {_SUPPORTED})"
    )


def _activation(fn: Any, where: str) -> str:
    name = getattr(fn, "__name__", None) or type(fn).__name__
    name = name.lower()
    if name in ("relu", "tanh"):
        return name
    raise ExportError(f"export_policy: {where} uses the activation {name!r}; relu and tanh are")


def _sbx_layers(model: Any, algo: str) -> tuple[list[np.ndarray], list[np.ndarray], str, str]:
    actor = model.policy.actor
    kind = type(actor).__name__
    wanted = "SquashedGaussianActor" if algo == "SAC" else "Actor"
    if kind != wanted:
        raise ExportError(
            f"export_policy: the {algo} actor is a {kind}, only the plain MLP actor "
            f"({wanted}) is exported"
        )
    params = model.policy.actor_state.params["params"]
    dense = sorted(
        (k for k in params if k.startswith("Dense_")), key=lambda k: int(k.split("_")[1])
    )
    others = [k for k in params if not k.startswith("Dense_")]
    if others or not dense:
        raise ExportError(f"export_policy: unexpected parameters in the actor: {others}")
    hidden = len(actor.net_arch)
    # SAC's actor ends with the mean and the log-std heads; the mode is tanh(mean).
    keep = dense[: hidden + 1]
    weights = [np.asarray(params[k]["kernel"], dtype=np.float32).T for k in keep]
    biases = [np.asarray(params[k]["bias"], dtype=np.float32) for k in keep]
    return weights, biases, _activation(actor.activation_fn, f"the {algo} actor"), "tanh"


def _torch_linear_stack(modules: list[Any], where: str) -> tuple[list[Any], str | None]:
    """The Linear layers of a Sequential and its one activation (None without hidden ones)."""
    linears, acts = [], set()
    for m in modules:
        kind = type(m).__name__
        if kind == "Linear":
            linears.append(m)
        elif kind in ("ReLU", "Tanh"):
            acts.add(kind.lower())
        elif kind != "Identity":
            raise ExportError(f"export_policy: {where} holds a {kind} layer")
    if len(acts) > 1:
        raise ExportError(f"export_policy: {where} mixes activations {sorted(acts)}")
    return linears, acts.pop() if acts else None


def _sb3_layers(model: Any, algo: str) -> tuple[list[np.ndarray], list[np.ndarray], str, str]:
    policy = model.policy
    if getattr(policy, "use_sde", False):
        raise ExportError("export_policy: gSDE policies are not exported (use_sde=True)")
    if algo == "PPO":
        fe = type(policy.pi_features_extractor).__name__
        if fe != "FlattenExtractor":
            raise ExportError(f"export_policy: the policy's features extractor is a {fe}")
        if type(policy.action_dist).__name__ != "DiagGaussianDistribution":
            raise ExportError("export_policy: PPO is exported with a Gaussian policy only")
        hidden, act = _torch_linear_stack(list(policy.mlp_extractor.policy_net), "the policy net")
        linears, output = [*hidden, policy.action_net], "clip"
        act = act or "relu"
    else:
        actor = policy.actor
        fe = type(actor.features_extractor).__name__
        if fe != "FlattenExtractor":
            raise ExportError(f"export_policy: the actor's features extractor is a {fe}")
        if algo == "SAC":
            hidden, act = _torch_linear_stack(list(actor.latent_pi), "the actor")
            linears, output = [*hidden, actor.mu], "tanh"
        else:
            mods = list(actor.mu)
            if not mods or type(mods[-1]).__name__ != "Tanh":
                raise ExportError("export_policy: the TD3/DDPG actor does not end with tanh")
            linears, act = _torch_linear_stack(mods[:-1], "the actor")
            output = "tanh"
        act = act or "relu"
    weights = [m.weight.detach().cpu().numpy().astype(np.float32) for m in linears]
    biases = [m.bias.detach().cpu().numpy().astype(np.float32) for m in linears]
    return weights, biases, act, output


def _model_scenario(model: Any) -> Scenario | None:
    env = model.get_env() if hasattr(model, "get_env") else None
    for candidate in (env, getattr(env, "unwrapped", None)):
        sc = getattr(candidate, "scenario", None)
        if isinstance(sc, Scenario):
            return sc
    try:
        found = env.get_attr("scenario")[0] if env is not None else None
    except Exception:  # a vector env without that attribute
        found = None
    return found if isinstance(found, Scenario) else None


def _reference_obs(model: Any, scenario: Scenario, rows: int, shield: str, seed: int) -> np.ndarray:
    """`rows` observations met by the model's deterministic actions under `shield`."""
    from .vector import VectorEnv

    envs = min(rows, 16)
    env = VectorEnv(scenario, num_envs=envs, shield=shield, seed=seed)
    obs, _ = env.reset(seed=seed)
    seen: list[np.ndarray] = []
    while sum(len(o) for o in seen) < rows:
        seen.append(np.asarray(obs, dtype=np.float32))
        action, _ = model.predict(seen[-1], deterministic=True)
        obs, *_ = env.step(np.asarray(action, dtype=np.float64))
    env.close()
    return np.concatenate(seen)[:rows]


def export_policy(
    model: Any,
    path: str | os.PathLike[str],
    *,
    scenario: str | Scenario | None = None,
    reference: int | np.ndarray = 1000,
    shield: str = "exact",
    seed: int = 0,
) -> Actor:
    """Writes the deterministic actor of ``model`` (SBX or Stable-Baselines3 SAC, TD3, DDPG;
    Stable-Baselines3 PPO) to ``path`` as a policy file and returns it as an :class:`Actor`.

    ``scenario`` is what it was trained on (a preset name, a file or a :class:`Scenario`;
    by default the scenario of the model's pyshield environment). ``reference`` is the number
    of observations (met by the model's own deterministic actions under ``shield``, from
    ``seed``) or an array of observations on which the learner's actions are recorded in the
    file; the exported network must give them within 1e-5, or :class:`ExportError` is raised
    and nothing is written.
    """
    library, version, algo = _library(model)
    supported = _OFF_POLICY + (("PPO",) if library == "stable-baselines3" else ())
    if algo not in supported:
        raise ExportError(f"export_policy: {library} {algo} is not exported ({_SUPPORTED})")
    sc: Scenario | None
    if scenario is None:
        sc = _model_scenario(model)
        if sc is None:
            raise ExportError(
                "export_policy: the model's environment is not a pyshield one: give scenario="
            )
    elif isinstance(scenario, Scenario):
        sc = scenario
    else:
        sc = Scenario.load(os.fspath(scenario))
    obs_space, act_space = model.observation_space, model.action_space
    if getattr(obs_space, "shape", None) is None or len(obs_space.shape) != 1:
        raise ExportError(
            f"export_policy: the model observes {obs_space}, an MLP policy file takes a vector"
        )
    if obs_space.shape[0] != sc.obs_dim:
        raise ExportError(
            f"export_policy: the model takes {obs_space.shape[0]} observation values, the "
            f"scenario '{sc.name}' gives {sc.obs_dim}"
        )
    if getattr(act_space, "shape", None) != (2,):
        raise ExportError(f"export_policy: the model's action space is {act_space}, not (2,)")
    if library == "sbx":
        weights, biases, activation, output = _sbx_layers(model, algo)
    else:
        weights, biases, activation, output = _sb3_layers(model, algo)
    if isinstance(reference, (int, np.integer)):
        obs = _reference_obs(model, sc, int(reference), shield, seed) if reference > 0 else None
    else:
        obs = np.asarray(reference, dtype=np.float32)
    actions = None
    if obs is not None:
        actions, _ = model.predict(obs, deterministic=True)
        actions = np.asarray(actions, dtype=np.float32)
    metadata = {
        "scenario": sc.name,
        "activation": activation,
        "output": output,
        "action_low": json.dumps([float(x) for x in act_space.low]),
        "action_high": json.dumps([float(x) for x in act_space.high]),
        "library": library,
        "library_version": version,
        "algorithm": algo,
    }
    actor = Actor.from_layers(weights, biases, metadata, obs, actions)
    err = actor.reference_error()
    if err is not None and not err[0] <= TOLERANCE:
        raise ExportError(
            f"export_policy: the exported network differs from the learner by {err[0]:.3g} on "
            f"reference row {err[1]} (at most {TOLERANCE:g}); nothing was written"
        )
    actor.save(os.fspath(path))
    return actor
