"""Policy files: a trained actor exported from SBX / Stable-Baselines3, run by `shieldsim
rollout --policy` and `pyshield.rollout(policy=...)`, logged to MCAP, and bad files refused."""

from __future__ import annotations

import json
import os
import struct
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

os.environ.setdefault("JAX_PLATFORMS", "cpu")

TIMING = ("steps_per_second", "wall_seconds", "threads")


@pytest.fixture(scope="module")
def sbx_actor(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A briefly trained SBX SAC actor on case 1 under the exact shield, exported."""
    pytest.importorskip("sbx")
    import pyshield
    from pyshield.sb3 import VecEnvAdapter
    from sbx import SAC

    env = VecEnvAdapter("case1", num_envs=2, seed=1, shield="exact")
    model = SAC(
        "MlpPolicy",
        env,
        learning_starts=200,
        batch_size=64,
        policy_kwargs={"net_arch": [64, 64]},
        seed=0,
        verbose=0,
    )
    model.learn(800)
    path = tmp_path_factory.mktemp("actor") / "sac.safetensors"
    actor = pyshield.export_policy(model, path, reference=500)
    err = actor.reference_error()
    assert err is not None and err[0] <= 1e-5
    assert actor.sizes == [11, 64, 64, 2]
    return path


def _cli(shieldsim: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(shieldsim), "rollout", *args], capture_output=True, text=True, check=check
    )


def _without_timing(summary: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in summary.items() if k not in TIMING}


@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_cli_and_python_give_the_same_summary_for_any_thread_count(
    shieldsim: Path, sbx_actor: Path, noise: float
) -> None:
    import pyshield

    results = []
    for threads in (1, 2, 4):
        args = ["--policy", str(sbx_actor), "--episodes", "40", "--seed", "7", "--json"]
        args += ["--threads", str(threads), "--policy-noise", str(noise)]
        cli = json.loads(_cli(shieldsim, *args).stdout)
        py = pyshield.rollout(
            "case1",
            episodes=40,
            seed=7,
            threads=threads,
            policy=sbx_actor,
            policy_noise=noise,
        )
        assert _without_timing(cli) == _without_timing(py)
        results.append(_without_timing(cli))
    assert results[0] == results[1] == results[2]
    assert results[0]["policy"] == "sac.safetensors"
    assert results[0]["policy_noise"] == noise
    # The exact shield keeps the task whatever the actor does.
    assert results[0]["violations"] == 0 and results[0]["infeasible_steps"] == 0


def test_noise_changes_the_episodes(sbx_actor: Path) -> None:
    import pyshield

    quiet = pyshield.rollout("case1", episodes=8, policy=sbx_actor, shield="none")
    noisy = pyshield.rollout("case1", episodes=8, policy=sbx_actor, shield="none", policy_noise=0.3)
    assert quiet["mean_return"] != noisy["mean_return"]


def test_the_rollout_runs_the_actor_python_sees(sbx_actor: Path) -> None:
    """The CLI's actions are the file's actor: an episode stepped in Python with
    `Actor.act` gives the return the rollout reports for that episode."""
    import pyshield

    actor = pyshield.load_policy(sbx_actor)
    summary = pyshield.rollout(
        "case1", episodes=1, seed=4, policy=actor, shield="cbf-qp", per_episode=True
    )
    env = pyshield.VectorEnv("case1", num_envs=1, seed=0, shield="cbf-qp")
    # The vector env runs environment 0's episodes on the streams (seed, 0, episode);
    # the rollout's episode 0 is (seed, 0, 0): the same start and the same disturbances.
    obs, _ = env.reset(seed=4)
    ret, done = 0.0, False
    while not done:
        action = actor.act(obs[0].astype(np.float32))
        obs, reward, _term, trunc, _info = env.step(action[None, :].astype(np.float64))
        ret += float(reward[0])
        done = bool(trunc[0])
    assert ret == pytest.approx(summary["episodes_stats"][0]["return"], abs=1e-9)


def test_the_log_of_an_exported_actor_opens_with_the_clis_channels(
    shieldsim: Path, sbx_actor: Path, tmp_path: Path
) -> None:
    import pyshield
    from mcap.reader import make_reader

    cli, py, builtin = tmp_path / "cli.mcap", tmp_path / "py.mcap", tmp_path / "random.mcap"
    _cli(shieldsim, "--policy", str(sbx_actor), "--episodes", "2", "--mcap", str(cli))
    _cli(shieldsim, "--episodes", "2", "--mcap", str(builtin))
    pyshield.rollout("case1", episodes=2, policy=sbx_actor, mcap=py)

    def channels(path: Path) -> set[tuple[str, str]]:
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
            assert summary is not None
            assert summary.statistics is not None and summary.statistics.message_count > 0
            return {(c.topic, summary.schemas[c.schema_id].name) for c in summary.channels.values()}

    assert channels(cli) == channels(py) == channels(builtin)
    assert cli.read_bytes() == py.read_bytes()


def test_a_policy_of_another_scenario_is_refused(
    shieldsim: Path, sbx_actor: Path, tmp_path: Path
) -> None:
    import pyshield

    r = _cli(shieldsim, "--policy", str(sbx_actor), "--scenario", "case2", check=False)
    assert r.returncode == 2
    assert str(sbx_actor) in r.stderr and "11 inputs" in r.stderr and "15 values" in r.stderr
    # Same observation size, another scenario: refused unless asked for.
    from conftest import REPO

    text = (REPO / "scenarios" / "case1.toml").read_text()
    assert 'name = "case1"' in text
    other = tmp_path / "other.toml"
    other.write_text(text.replace('name = "case1"', 'name = "other"', 1))
    r = _cli(shieldsim, "--policy", str(sbx_actor), "--scenario", str(other), check=False)
    assert r.returncode == 2 and "'case1'" in r.stderr and "--any-scenario" in r.stderr
    ok = _cli(shieldsim, "--policy", str(sbx_actor), "--scenario", str(other), "--any-scenario")
    assert ok.returncode == 0
    with pytest.raises(pyshield.PolicyFileError, match="15 values"):
        pyshield.rollout("case2", episodes=1, policy=sbx_actor)


# --- bad files -------------------------------------------------------------------------------


def _write(
    path: Path, tensors: dict[str, tuple[str, list[int], bytes]], meta: dict[str, str]
) -> None:
    """A safetensors file written by hand, so that a test can break any part of it."""
    header: dict[str, Any] = {"__metadata__": meta} if meta else {}
    offset = 0
    for name, (dtype, shape, data) in tensors.items():
        header[name] = {
            "dtype": dtype,
            "shape": shape,
            "data_offsets": [offset, offset + len(data)],
        }
        offset += len(data)
    h = json.dumps(header).encode()
    h += b" " * (-len(h) % 8)
    path.write_bytes(struct.pack("<Q", len(h)) + h + b"".join(d for _, _, d in tensors.values()))


def _parts(path: Path) -> tuple[dict[str, tuple[str, list[int], bytes]], dict[str, str]]:
    raw = path.read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    meta = header.pop("__metadata__", {})
    data = raw[8 + n :]
    tensors = {
        k: (v["dtype"], v["shape"], data[v["data_offsets"][0] : v["data_offsets"][1]])
        for k, v in sorted(header.items(), key=lambda kv: kv[1]["data_offsets"][0])
    }
    return tensors, meta


def _bad_files(good: Path, tmp: Path) -> dict[str, tuple[Path, str]]:
    tensors, meta = _parts(good)
    out: dict[str, tuple[Path, str]] = {}

    def variant(name: str, reason: str, t: dict[str, Any], m: dict[str, str]) -> None:
        p = tmp / f"{name}.safetensors"
        _write(p, t, m)
        out[name] = (p, reason)

    trunc = tmp / "truncated.safetensors"
    trunc.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    out["truncated"] = (trunc, "not a safetensors file")
    empty = tmp / "empty.safetensors"
    empty.write_bytes(b"")
    out["empty"] = (empty, "not a safetensors file")
    w0 = tensors["layer.0.weight"]
    # Wrong shapes: a weight of another width.
    t = dict(tensors)
    t["layer.0.weight"] = ("F32", [w0[1][0], w0[1][1] - 1], w0[2][: -4 * w0[1][0]])
    variant("shape", "layer.0.weight' has shape", t, meta)
    # Wrong dtype: the same bytes as float16 pairs.
    t = dict(tensors)
    t["layer.0.weight"] = ("F16", [w0[1][0], w0[1][1] * 2], w0[2])
    variant("dtype", "is F16, expected F32", t, meta)
    variant("no-metadata", "metadata key 'format' is missing", tensors, {})
    m = dict(meta)
    del m["sizes"]
    variant("no-sizes", "metadata key 'sizes' is missing", tensors, m)
    m = dict(meta, activation="gelu")
    variant("activation", "expected relu or tanh", tensors, m)
    t = dict(tensors)
    values = np.frombuffer(w0[2], dtype="<f4").copy()
    values[5] = np.nan
    t["layer.0.weight"] = ("F32", w0[1], values.tobytes())
    variant("nan", "non-finite value (NaN) at flat index 5", t, meta)
    t = {k: v for k, v in tensors.items() if k != "layer.1.bias"}
    variant("missing-tensor", "tensor 'layer.1.bias' is missing", t, meta)
    # Metadata that does not describe the network: the recorded actions give it away.
    m = dict(meta, output="clip")
    variant("lying-metadata", "the recorded action of reference row", tensors, m)
    return out


def test_bad_policy_files_exit_2_with_the_file_and_the_reason(
    shieldsim: Path, sbx_actor: Path, tmp_path: Path
) -> None:
    import pyshield

    for name, (path, reason) in _bad_files(sbx_actor, tmp_path).items():
        r = _cli(shieldsim, "--policy", str(path), "--episodes", "1", check=False)
        assert r.returncode == 2, (name, r.stderr)
        assert str(path) in r.stderr and reason in r.stderr, (name, r.stderr)
        assert "panicked" not in r.stderr
        with pytest.raises(pyshield.PolicyFileError) as e:
            pyshield.load_policy(path)
        assert e.value.path == str(path) and reason in e.value.reason, name


# --- what export_policy takes and refuses ----------------------------------------------------


@pytest.mark.parametrize("algo", ["SAC", "TD3", "DDPG", "PPO"])
def test_stable_baselines3_actors_export_exactly(algo: str, tmp_path: Path) -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    import pyshield
    from pyshield.sb3 import VecEnvAdapter

    env = VecEnvAdapter("case2", num_envs=2, seed=0, shield="none")
    kwargs: dict[str, Any] = {"policy_kwargs": {"net_arch": [32, 48]}, "seed": 0}
    if algo == "PPO":
        kwargs["n_steps"] = 64
        kwargs["batch_size"] = 64
    else:
        kwargs["learning_starts"] = 50
    model = getattr(sb3, algo)("MlpPolicy", env, **kwargs)
    model.learn(200)
    actor = pyshield.export_policy(model, tmp_path / "a.safetensors", reference=300)
    err = actor.reference_error()
    assert err is not None and err[0] <= 1e-5
    meta = actor.metadata
    assert meta["library"] == "stable-baselines3" and meta["algorithm"] == algo
    assert meta["activation"] == ("tanh" if algo == "PPO" else "relu")
    assert meta["output"] == ("clip" if algo == "PPO" else "tanh")
    assert actor.sizes == [15, 32, 48, 2]


def test_an_sbx_td3_actor_exports_exactly(tmp_path: Path) -> None:
    pytest.importorskip("sbx")
    import pyshield
    from pyshield.sb3 import VecEnvAdapter
    from sbx import TD3

    env = VecEnvAdapter("case1", num_envs=2, seed=0, shield="cbf-qp")
    model = TD3("MlpPolicy", env, learning_starts=50, policy_kwargs={"net_arch": [32]}, seed=0)
    model.learn(200)
    actor = pyshield.export_policy(model, tmp_path / "td3.safetensors", reference=300)
    err = actor.reference_error()
    assert err is not None and err[0] <= 1e-5
    assert actor.metadata["algorithm"] == "TD3" and actor.sizes == [11, 32, 2]


def test_what_cannot_be_exported_is_refused(tmp_path: Path) -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium
    import pyshield

    pendulum = sb3.SAC("MlpPolicy", gymnasium.make("Pendulum-v1"), seed=0)
    with pytest.raises(pyshield.ExportError, match="3 observation values.*gives 11"):
        pyshield.export_policy(pendulum, tmp_path / "p.safetensors", scenario="case1")
    env = gymnasium.make("pyshield/Case1-v0")
    a2c = sb3.A2C("MlpPolicy", env, seed=0)
    with pytest.raises(pyshield.ExportError, match="A2C is not exported"):
        pyshield.export_policy(a2c, tmp_path / "a.safetensors")
    import torch

    elu = sb3.SAC("MlpPolicy", env, policy_kwargs={"activation_fn": torch.nn.ELU}, seed=0)
    with pytest.raises(pyshield.ExportError, match="ELU"):
        pyshield.export_policy(elu, tmp_path / "e.safetensors")
    with pytest.raises(pyshield.ExportError, match="not an SBX or Stable-Baselines3 model"):
        pyshield.export_policy(object(), tmp_path / "o.safetensors")
    assert not any(tmp_path.glob("*.safetensors"))


def test_actor_act_checks_its_input(sbx_actor: Path) -> None:
    import pyshield

    actor = pyshield.load_policy(sbx_actor)
    obs, actions = actor.reference()
    assert np.abs(actor.act(obs) - actions).max() <= 1e-5
    assert actor.act(obs[0]).shape == (2,)
    with pytest.raises(pyshield.InputError, match=r"\(11,\) or \(N, 11\)"):
        actor.act(np.zeros(10))
    bad = obs[:3].copy()
    bad[1, 2] = np.nan
    with pytest.raises(pyshield.InputError, match="row 1"):
        actor.act(bad)
