"""The Gymnasium environments, the vector environment and the Stable-Baselines3 adapter."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pyshield
import pytest
from gymnasium.utils.env_checker import check_env

PRESETS = ["pyshield/Case1-v0", "pyshield/Case2-v0"]
MODES = ["exact", "cbf-qp", "none"]


@pytest.mark.parametrize("env_id", PRESETS)
@pytest.mark.parametrize("shield", MODES)
def test_gymnasium_check_env_passes(env_id: str, shield: str) -> None:
    env = gym.make(env_id, shield=shield, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


@pytest.mark.parametrize("env_id", PRESETS)
def test_stable_baselines3_check_env_passes(env_id: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(gym.make(env_id).unwrapped, warn=True)


def run_episode(env: gym.Env, seed: int | None, policy) -> tuple[list, dict]:
    obs, info = env.reset(seed=seed)
    trajectory = [obs]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        trajectory.append(obs)
        assert not terminated
        if truncated:
            return trajectory, info


def test_a_greedy_learner_is_kept_on_task_in_every_episode() -> None:
    env = gym.make("pyshield/Case1-v0", shield="exact")
    (gx, gy), _ = env.unwrapped.scenario.goal

    def greedy(obs: np.ndarray) -> np.ndarray:
        d = np.array([gx - obs[0], gy - obs[1]])
        return (d / max(np.linalg.norm(d), 1e-9)).astype(np.float32)

    for k in range(3):
        traj, info = run_episode(env, 10 if k == 0 else None, greedy)
        assert len(traj) == 301
        assert info["satisfied"] is True and info["robustness"] > 0
        assert info["episode_stats"]["length"] == 300
        assert info["episode_stats"]["proven_start"] is True
    unshielded = gym.make("pyshield/Case1-v0", shield="none")
    _, info = run_episode(unshielded, 10, greedy)
    assert info["satisfied"] is False, "the greedy learner alone must miss the chargers"
    assert info["episode_stats"]["proven_start"] is False, "no shield proves nothing"


def _case1_with(spec: str, start: str, extra: str = "") -> str:
    """case1.toml with another spec, start and lines of `[shield]`."""
    case1 = Path(__file__).resolve().parents[2] / "scenarios" / "case1.toml"
    out = case1.read_text().replace("G[0,210] F[0,90] (charger1 | charger2)", spec, 1)
    lines = [
        f"start = {start}" if line.startswith("start = ") else line for line in out.splitlines()
    ]
    return "\n".join(lines).replace("[shield]", "[shield]\n" + extra, 1) + "\n"


def test_shield_params_hold_a_fixed_start_to_the_loaders_check(tmp_path: Path) -> None:
    """A fixed start 2 steps inside its worst case: a margin of 2 cm takes the closing speed
    from 0.16 to 0.12 m/step, and the start is refused as the loader refuses it."""
    path = tmp_path / "tight.toml"
    path.write_text(_case1_with("F[0,40] charger2", '{ type = "fixed", position = [3.12, 9.0] }'))
    env = pyshield.make_env(str(path))
    env.reset(seed=0)
    with pytest.raises(pyshield.InfeasibleStartError, match="barrier there is"):
        pyshield.make_env(str(path), shield_params={"margin": 0.02})


def test_best_effort_runs_from_a_start_it_cannot_prove(tmp_path: Path) -> None:
    path = tmp_path / "late.toml"
    start = '{ type = "fixed", position = [1.0, 9.0] }'
    path.write_text(_case1_with("F[0,3] charger2", start, 'guarantee = "best-effort"'))
    env = pyshield.make_env(str(path))
    env.reset(seed=0)
    truncated = False
    while not truncated:
        _obs, _r, _term, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["satisfied"] is False
    assert info["episode_stats"]["proven_start"] is False
    assert info["episode_stats"]["max_lateness"] > 30


def test_info_carries_the_shield_report_and_executed_action() -> None:
    env = gym.make("pyshield/Case2-v0", shield="cbf-qp")
    env.reset(seed=4)
    u_max = env.unwrapped.u_max
    _, _, _, _, info = env.step(np.array([1.0, 1.0], dtype=np.float32))
    for key in ("u", "u_rl", "u_cbf", "barrier", "slack", "intervened", "event", "deadline"):
        assert key in info
    np.testing.assert_allclose(info["u_rl"], [u_max, u_max])
    assert np.linalg.norm(info["u"]) <= u_max * (1 + 1e-12)
    np.testing.assert_allclose(info["executed_action"], info["u"] / u_max, rtol=1e-6)


def test_seeding_follows_gymnasium_conventions() -> None:
    env = gym.make("pyshield/Case2-v0")
    a, _ = env.reset(seed=123)
    b, _ = env.reset()
    c, _ = env.reset(seed=123)
    np.testing.assert_array_equal(a, c)
    assert not np.array_equal(a, b), "the next episode starts elsewhere"
    # Unseeded environments differ from each other.
    starts = {tuple(gym.make("pyshield/Case2-v0").reset()[0][:2]) for _ in range(4)}
    assert len(starts) > 1


def test_bad_actions_raise_value_errors() -> None:
    env = gym.make("pyshield/Case1-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(pyshield.InputError, match=r"shape \(2,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(pyshield.ParameterError, match="shield mode"):
        pyshield.make_env("case1", shield="fast")
    with pytest.raises(pyshield.ScenarioError, match="no such file, and not a built-in preset"):
        pyshield.make_env("no/such/file.toml")
    with pytest.raises(pyshield.InputError, match="expected two numbers"):
        env.step(np.array(["a", "b"]))


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda: pyshield.VectorEnv("case1", num_envs=2, threads=100_000),
            r"threads = 100000 must be in \[1, 256\]",
        ),
        (
            lambda: pyshield.VectorEnv("case1", num_envs=2, threads=0),
            r"threads = 0 must be in \[1, 256\]",
        ),
        (
            lambda: pyshield.VectorEnv("case1", num_envs=10**12),
            r"num_envs = 1000000000000 must be in \[1, 1048576\]",
        ),
        (lambda: pyshield.VectorEnv("case1", num_envs=2, seed=-1), r"seed = -1 must be in \[0, "),
        (
            lambda: pyshield.VectorEnv("case1", num_envs=2, seed=1.5),
            "seed: expected an integer, got float",
        ),
        (
            lambda: pyshield.rollout("case1", episodes=0),
            r"episodes = 0 must be in \[1, 100000000\]",
        ),
        (
            lambda: pyshield.rollout("case1", episodes=2**64 - 1),
            "episodes = 18446744073709551615 must be in",
        ),
        (
            lambda: pyshield.rollout("case1", episodes=2, threads=10**6),
            "threads = 1000000 must be in",
        ),
        (
            lambda: gym.make("pyshield/Case1-v0").reset(seed=2**64),
            r"seed = 18446744073709551616 must be in \[0, ",
        ),
        (
            lambda: pyshield.make_env("case1", render_size=0),
            r"render_size = 0 must be in \[16, 16384\]",
        ),
        (
            lambda: pyshield.sb3.VecEnvAdapter("case1", num_envs=-1),
            r"num_envs = -1 must be in \[1, ",
        ),
        (
            lambda: pyshield.make_env("case1", shield_params={"gamma": "x"}),
            r"shield_params\['gamma'\]: expected a number",
        ),
    ],
)
def test_counts_and_seeds_out_of_range_are_parameter_errors(make, message: str) -> None:
    """Not an OverflowError from the conversion to Rust, a hang on 100,000 threads or an
    abort on a trillion environments: a ParameterError that names the value."""
    import pyshield.sb3  # noqa: F401  (the adapter case)

    with pytest.raises(pyshield.ParameterError, match=message):
        make()


def test_a_failed_sb3_step_does_not_keep_its_actions() -> None:
    from pyshield.sb3 import VecEnvAdapter

    venv = VecEnvAdapter("case1", num_envs=4)
    venv.reset()
    venv.step_async(np.zeros((3, 2)))
    with pytest.raises(pyshield.InputError, match="shape"):
        venv.step_wait()
    with pytest.raises(pyshield.InputError, match=r"step_wait\(\) without step_async"):
        venv.step_wait()


def test_make_env_reads_a_scenario_file(tmp_path) -> None:
    from conftest import REPO

    text = (REPO / "scenarios" / "case1.toml").read_text()
    path = tmp_path / "mine.toml"
    path.write_text(text)
    env = pyshield.make_env(str(path))
    obs, _ = env.reset(seed=1)
    assert obs.shape == (11,)
    bad = tmp_path / "bad.toml"
    bad.write_text(text + "\nunknown_key = 3\n")
    with pytest.raises(pyshield.ScenarioError) as info:
        pyshield.make_env(str(bad))
    assert info.value.origin == str(bad) and info.value.line > 1


def test_shield_params_replace_the_scenario_shield_table() -> None:
    sc = pyshield.Scenario.load("case1")
    assert sc.shield_params == {"gamma": 0.5, "k_slack": 1e4, "margin": 1e-9, "qp_margin": 0.05}
    bare = sc.with_shield(qp_margin=0.0, gamma=0.25)
    assert bare.shield_params["qp_margin"] == 0.0 and bare.shield_params["gamma"] == 0.25
    assert sc.shield_params["qp_margin"] == 0.05, "with_shield returns a new scenario"
    env = gym.make("pyshield/Case1-v0", shield="cbf-qp", shield_params={"qp_margin": 0.0})
    assert env.unwrapped.scenario.shield_params["qp_margin"] == 0.0
    vec = pyshield.VectorEnv("case1", num_envs=2, shield="cbf-qp", shield_params={"gamma": 1.0})
    assert vec.scenario.shield_params["gamma"] == 1.0
    with pytest.raises(pyshield.ParameterError, match="unknown key 'qp_marign'"):
        pyshield.make_env("case1", shield_params={"qp_marign": 0.0})
    with pytest.raises(pyshield.ParameterError, match="gamma"):
        sc.with_shield(gamma=-1.0)
    with pytest.raises(pyshield.ParameterError, match="leaves nothing of region 'charger1'"):
        pyshield.VectorEnv("case1", shield_params={"qp_margin": 0.6})


def test_the_qp_margin_changes_what_the_cbf_qp_does() -> None:
    """Same seed, same actions: only the margin differs, and so do the executed actions."""
    runs = []
    for margin in (0.0, 0.05):
        env = pyshield.VectorEnv(
            "case1", num_envs=4, seed=3, shield="cbf-qp", shield_params={"qp_margin": margin}
        )
        env.reset(seed=3)
        away = np.tile(np.array([[1.0, 1.0]], dtype=np.float32), (4, 1))
        executed = [env.step(away)[4]["u"] for _ in range(120)]
        runs.append(np.array(executed))
    assert not np.array_equal(runs[0], runs[1])


def test_rgb_array_render_draws_the_arena_and_the_trail() -> None:
    env = gym.make("pyshield/Case1-v0", render_mode="rgb_array", render_size=200)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (200, 200, 3) and first.dtype == np.uint8
    for _ in range(60):
        env.step(np.array([1.0, 0.0], dtype=np.float32))
    later = env.render()
    assert (later != first).any()
    # The agent is drawn in red.
    red = (later[..., 0] > 180) & (later[..., 1] < 80) & (later[..., 2] < 80)
    assert red.sum() > 10


def test_record_video_writes_a_file(tmp_path) -> None:
    from gymnasium.wrappers import RecordVideo

    env = gym.make("pyshield/Case1-v0", render_mode="rgb_array", render_size=128)
    folder = tmp_path / "videos"  # a folder that does not exist yet
    env = RecordVideo(env, str(folder), episode_trigger=lambda k: k == 0, disable_logger=True)
    run_episode(env, 0, lambda obs: np.array([0.5, 0.5], dtype=np.float32))
    env.close()
    videos = list(folder.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


# -- VectorEnv ------------------------------------------------------------------------------


def test_vector_env_is_a_gymnasium_vector_env_with_next_step_autoreset() -> None:
    venv = pyshield.VectorEnv("case1", num_envs=5, seed=2, shield="exact", threads=2)
    assert isinstance(venv, gym.vector.VectorEnv)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, _ = venv.reset(seed=2)
    assert obs.shape == (5, 11) and venv.observation_space.contains(obs)
    actions = np.tile(np.array([0.3, -0.2], dtype=np.float32), (5, 1))
    for step in range(1, 301):
        obs, rew, term, trunc, info = venv.step(actions)
        assert venv.observation_space.contains(obs)
        assert not term.any()
        assert trunc.all() == (step == 300)
    assert info["_episode_stats"].all() and info["satisfied"].all()
    assert set(info["episode_stats"]) == set(pyshield.vector.EPISODE_KEYS)
    np.testing.assert_array_equal(info["episode_stats"]["length"], 300)
    # The next step starts new episodes: reward 0, full time left, no flags.
    obs, rew, term, trunc, info = venv.step(actions)
    np.testing.assert_array_equal(rew, 0.0)
    np.testing.assert_array_equal(obs[:, -1], 1.0)
    assert not trunc.any() and "episode_stats" not in info


def test_vector_info_is_laid_out_as_gymnasium_does() -> None:
    """The info `VectorEnv.step` returns (built in Rust): every per-step entry over all
    environments with an all-true, read-only `_key` mask; the executed action in action units;
    and, at the step that ends episodes, `satisfied` and `robustness` as the columns of
    `episode_stats`, each masked by the environments whose episode ended."""
    sc = pyshield.Scenario.load("case1")
    venv = pyshield.VectorEnv(sc, num_envs=4, seed=6, shield="exact", threads=2)
    venv.reset(seed=6)
    twin = pyshield._pyshield.BatchCore(sc, 4, seed=6, threads=2, action_scale=sc.u_max)
    twin.reset(6)
    rng = np.random.default_rng(6)
    per_step = ("u", "u_cbf", "executed_action", "barrier", "slack", "intervened")
    for step in range(1, 302):
        actions = rng.uniform(-1, 1, size=(4, 2)).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(actions)
        dicts = twin.step(actions)  # one dict per ended episode: the values to compare with
        ended = step == 300
        expected = [k for key in per_step for k in (key, "_" + key)]  # each beside its mask
        if ended:
            expected += ["episode_stats", "_episode_stats", "satisfied", "_satisfied"]
            expected += ["robustness", "_robustness"]
        assert list(info) == expected, step
        assert len(dicts) == (4 if ended else 0)
        for key in per_step:
            assert info[key].shape[0] == 4, key
            mask = info["_" + key]
            assert mask.dtype == np.bool_ and mask.shape == (4,) and mask.all(), key
            assert not mask.flags.writeable, key
        assert info["executed_action"].dtype == np.float32
        np.testing.assert_array_equal(
            info["executed_action"], np.clip(info["u"] / sc.u_max, -1, 1).astype(np.float32)
        )
        np.testing.assert_array_equal(info["u"], twin.executed)
        np.testing.assert_array_equal(info["barrier"], twin.barrier)
        if ended:
            assert info["_episode_stats"].all() and trunc.all()
            for i, d in dicts:
                assert info["satisfied"][i] == d["satisfied"] and info["_satisfied"][i]
                assert info["robustness"][i] == d["robustness"] and info["_robustness"][i]
                assert all(info["episode_stats"][k][i] == v for k, v in d.items())
    # A write into the shared mask is refused instead of corrupting every later step.
    with pytest.raises(ValueError):
        info["_u"][0] = False


def test_vector_steps_report_what_the_per_episode_dicts_report() -> None:
    """`BatchCore.step_vector` (arrays, the ended episodes as VectorEnv's info lays them out)
    against `step` (one dict per ended episode, what the SB3 adapter reads), on twin
    batches."""
    sc = pyshield.Scenario.load("case2")
    a = pyshield._pyshield.BatchCore(sc, 6, shield="cbf-qp", seed=4, action_scale=sc.u_max)
    b = pyshield._pyshield.BatchCore(sc, 6, shield="cbf-qp", seed=4, action_scale=sc.u_max)
    a.reset(4)
    b.reset(4)
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(301):
        actions = rng.uniform(-1.2, 1.2, size=(6, 2))
        dicts = a.step(actions)
        arrays = b.step_vector(actions)
        np.testing.assert_array_equal(a.obs, b.obs)
        expected = np.clip(b.executed / sc.u_max, -1.0, 1.0).astype(np.float32)
        np.testing.assert_array_equal(b.executed_action, expected)
        if not dicts:
            assert arrays is None
            continue
        assert arrays is not None
        mask, values = arrays
        assert list(np.flatnonzero(mask)) == [i for i, _ in dicts]
        for i, d in dicts:
            for key, v in d.items():
                assert values[key][i] == v, key
        # Zero (false) for every environment whose episode did not end.
        for key, column in values.items():
            assert column.shape == (6,) and not np.any(column[~mask]), key
        ended += len(dicts)
    assert ended == 6


def test_vector_actions_of_every_layout_step_alike() -> None:
    """float32 and float64 arrays read in place, a non-contiguous view, Fortran-ordered arrays
    (contiguous column by column), a list and an integer array (through numpy) give the same
    steps; a NaN in a float32 array is named, and so is a value too large once scaled."""
    sc = pyshield.Scenario.load("case1")
    cores = [pyshield._pyshield.BatchCore(sc, 3, seed=5, action_scale=sc.u_max) for _ in range(7)]
    for c in cores:
        c.reset(5)
    rng = np.random.default_rng(3)
    for _ in range(40):
        a32 = rng.uniform(-1.5, 1.5, size=(3, 2)).astype(np.float32)
        wide = np.zeros((3, 4))
        wide[:, ::2] = a32
        layouts = [
            a32,
            a32.astype(np.float64),
            wide[:, ::2],
            a32.tolist(),
            np.asfortranarray(a32),
            np.asfortranarray(a32.astype(np.float64)),
            np.sign(a32).astype(int),
        ]
        for c, a in zip(cores, layouts):
            c.step_vector(a)
        for c in cores[1:6]:
            np.testing.assert_array_equal(c.obs, cores[0].obs)
            np.testing.assert_array_equal(c.executed, cores[0].executed)
    bad = np.zeros((3, 2), dtype=np.float32)
    bad[2, 1] = np.nan
    with pytest.raises(pyshield.InputError, match="row 2, column 1"):
        cores[0].step_vector(bad)
    with pytest.raises(pyshield.InputError, match=r"shape \(3, 2\)"):
        cores[0].step_vector(np.zeros((2, 2), dtype=np.float32))
    # A contiguous float64 array at an odd byte offset (not aligned) steps as its copy does.
    raw = np.zeros(3 * 2 * 8 + 1, dtype=np.uint8)
    odd = raw[1:].view(np.float64).reshape(3, 2)
    odd[...] = 0.5
    twins = [pyshield._pyshield.BatchCore(sc, 3, seed=5, action_scale=sc.u_max) for _ in range(2)]
    for c in twins:
        c.reset(5)
    twins[0].step_vector(odd)
    twins[1].step_vector(odd.copy())
    np.testing.assert_array_equal(twins[0].obs, twins[1].obs)
    # Finite, but not once scaled: refused before any environment moves.
    wide_scale = pyshield._pyshield.BatchCore(sc, 3, seed=5, action_scale=1e300)
    wide_scale.reset(5)
    huge = np.zeros((3, 2))
    huge[1, 0] = 1e10
    with pytest.raises(pyshield.InputError, match=r"row 1, column 0 is not a finite number once"):
        wide_scale.step_vector(huge)
    # ... and nothing moved: the next good step equals a twin's that never saw the bad one.
    twin = pyshield._pyshield.BatchCore(sc, 3, seed=5, action_scale=1e300)
    twin.reset(5)
    wide_scale.step_vector(np.zeros((3, 2)))
    twin.step_vector(np.zeros((3, 2)))
    np.testing.assert_array_equal(wide_scale.obs, twin.obs)


def test_the_benchmarks_rust_loop_steps_the_batch_as_step_does() -> None:
    """`BatchCore._time_rust_loop` (the Rust loop `bench/python_vector_env.py` times beside
    `VectorEnv.step`) steps the batch as `step_vector` does, and refuses bad pools."""
    sc = pyshield.Scenario.load("case1")
    a = pyshield._pyshield.BatchCore(sc, 5, seed=3, action_scale=sc.u_max)
    b = pyshield._pyshield.BatchCore(sc, 5, seed=3, action_scale=sc.u_max)
    a.reset(3)
    b.reset(3)
    rng = np.random.default_rng(2)
    pool = [rng.uniform(-1, 1, size=(5, 2)).astype(np.float32) for _ in range(3)]
    wall = a._time_rust_loop(pool, 310)
    assert wall > 0.0
    for k in range(310):
        b.step_vector(pool[k % 3])
    a.step_vector(pool[310 % 3])
    b.step_vector(pool[310 % 3])
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.barrier, b.barrier)
    with pytest.raises(pyshield.InputError, match="pool"):
        a._time_rust_loop([], 1)
    with pytest.raises(pyshield.InputError, match=r"pool\[1\]"):
        a._time_rust_loop([pool[0], np.zeros((4, 2))], 1)
    with pytest.raises(pyshield.InputError, match=r"pool\[0\]"):
        a._time_rust_loop([np.full((5, 2), np.nan)], 1)


def vector_trace(threads: int, n: int = 70, steps: int = 40) -> bytes:
    venv = pyshield.VectorEnv("case2", num_envs=n, seed=9, shield="cbf-qp", threads=threads)
    rng = np.random.default_rng(0)
    out = [venv.reset(seed=9)[0].tobytes()]
    for _ in range(steps):
        obs, rew, _, _, info = venv.step(rng.uniform(-1, 1, size=(n, 2)))
        out += [obs.tobytes(), rew.tobytes(), info["u"].tobytes(), info["barrier"].tobytes()]
    return b"".join(out)


def test_vector_env_is_bit_identical_for_any_thread_count() -> None:
    one = vector_trace(1)
    assert one == vector_trace(2)
    assert one == vector_trace(3)


def test_vector_env_copy_semantics() -> None:
    copied = pyshield.VectorEnv("case1", num_envs=3, seed=0)
    a, _ = copied.reset()
    b = copied.step(np.zeros((3, 2)))[0]
    assert not np.shares_memory(a, b)
    shared = pyshield.VectorEnv("case1", num_envs=3, seed=0, copy=False)
    a, _ = shared.reset()
    b = shared.step(np.zeros((3, 2)))[0]
    assert a is b, "copy=False returns the buffer Rust writes in place"


def test_vector_env_fresh_arrays_equal_the_shared_buffers_and_stay_put() -> None:
    """copy=True has Rust write each step into arrays no one holds: the values equal
    copy=False's bit for bit (across an episode's end and a reset), and no later step or reset
    changes an array returned before."""
    n, keys = 5, ("u", "u_cbf", "executed_action", "barrier", "slack", "intervened")
    fresh = pyshield.VectorEnv("case2", num_envs=n, seed=4, copy=True)
    shared = pyshield.VectorEnv("case2", num_envs=n, seed=4, copy=False)
    rng = np.random.default_rng(1)
    kept: list[tuple[np.ndarray, bytes]] = []
    ended = False
    for round_ in range(2):
        a, _ = fresh.reset(seed=4 + round_)
        b, _ = shared.reset(seed=4 + round_)
        assert a.tobytes() == b.tobytes()
        kept.append((a, a.tobytes()))
        for _ in range(310 if round_ == 0 else 20):  # past the end of the 300-step episode
            act = rng.uniform(-1, 1, size=(n, 2))
            out_f, out_s = fresh.step(act), shared.step(act)
            for x, y in zip(out_f[:4], out_s[:4]):
                assert x.tobytes() == y.tobytes()
                kept.append((x, x.tobytes()))
            for k in keys:
                assert out_f[4][k].tobytes() == out_s[4][k].tobytes(), k
                kept.append((out_f[4][k], out_f[4][k].tobytes()))
            assert ("episode_stats" in out_f[4]) == ("episode_stats" in out_s[4])
            ended = ended or "episode_stats" in out_f[4]
    assert ended, "the run crossed an episode's end"
    for array, snapshot in kept:
        assert array.tobytes() == snapshot, "an array returned with copy=True was overwritten"


def test_vector_env_copy_writes_again_only_arrays_python_dropped() -> None:
    """copy=True writes a step into the arrays of the last step that Python dropped (the
    warmest ones), array by array, and never into one Python still holds: here the loop keeps
    the observations only, so they alternate between two arrays while the others stay put."""
    n = 6
    venv = pyshield.VectorEnv("case1", num_envs=n, seed=2, copy=True)
    twin = pyshield.VectorEnv("case1", num_envs=n, seed=2, copy=False)
    venv.reset(seed=2)
    twin.reset(seed=2)
    rng = np.random.default_rng(4)
    held, snapshot, ids = None, b"", set()
    first = None
    for step in range(40):
        act = rng.uniform(-1, 1, size=(n, 2))
        obs, rew, _, _, info = venv.step(act)
        expected = twin.step(act)
        assert obs.tobytes() == expected[0].tobytes() and rew.tobytes() == expected[1].tobytes()
        if held is not None:
            assert obs is not held and held.tobytes() == snapshot, step
        now = (id(rew), id(info["u"]), id(info["barrier"]))
        if first is None:
            first = now
        assert now == first, "a dropped array is written again in place"
        ids.add(id(obs))
        held, snapshot = obs, obs.tobytes()
        del rew, info
    assert len(ids) == 2, "the kept observations alternate between two arrays"


def test_vector_env_never_writes_an_array_someone_can_still_see_or_cannot_write() -> None:
    """copy=True leaves alone an array the learner dropped but still holds a weak reference to,
    and one it made read-only before dropping it (the step goes on in a new array); and an
    array of the batch's own passed back as the actions, with copy=False, is read before the
    step overwrites it, as a copy of it would be."""
    import weakref

    n = 3
    venv = pyshield.VectorEnv("case1", num_envs=n, seed=8, copy=True)
    venv.reset(seed=8)
    act = np.full((n, 2), 0.3, dtype=np.float32)
    venv.step(act)
    obs, rew, *_ = venv.step(act)
    seen, snapshot = weakref.ref(rew), rew.tobytes()
    obs.setflags(write=False)
    del obs, rew
    new_obs, new_rew, *_ = venv.step(act)  # neither dropped array may be written
    assert seen() is not None and seen() is not new_rew and seen().tobytes() == snapshot
    assert new_obs.flags.writeable
    # Dropped with no reference of any kind: written again in place (the warmest array; the
    # batch keeps it alive, so its id stays its own).
    kept_id = id(new_rew)
    del new_obs, new_rew
    again = venv.step(act)[1]
    assert id(again) == kept_id
    # An array let go of while a step starts is freed after the step: its weak reference's
    # callback, which writes into the actions, cannot change them between check and step.
    fired = []
    acts = np.full((n, 2), 0.3, dtype=np.float32)

    def spoil(_: object) -> None:
        acts[2, 0] = np.inf
        fired.append(True)

    first = venv.step(acts)
    hook = weakref.ref(first[1], spoil)  # the rewards: held only weakly once `first` goes
    del first
    second = venv.step(acts)  # the hooked rewards become the spare
    venv.step(acts)  # the spare is let go of here, and freed after the step
    assert fired and hook() is None
    del second
    # copy=False: the batch's executed actions (in action units) fed back as the actions.
    shared = pyshield.VectorEnv("case1", num_envs=n, seed=8, copy=False)
    twin = pyshield.VectorEnv("case1", num_envs=n, seed=8, copy=False)
    shared.reset(seed=8)
    twin.reset(seed=8)
    a, b = shared.step(act), twin.step(act)
    for _ in range(5):
        fed = a[4]["executed_action"]
        copied = fed.copy()
        a, b = shared.step(fed), twin.step(copied)
        assert a[0].tobytes() == b[0].tobytes()


def test_a_buffer_rust_cannot_write_is_a_state_error() -> None:
    venv = pyshield.VectorEnv("case1", num_envs=2, seed=0, copy=False)
    venv.reset()
    venv.core.barrier.setflags(write=False)
    with pytest.raises(pyshield.StateError, match="barrier"):
        venv.step(np.zeros((2, 2)))
    venv.core.barrier.setflags(write=True)
    venv.step(np.zeros((2, 2)))  # and the batch carries on
    venv.core.obs.setflags(write=False)
    with pytest.raises(pyshield.StateError, match="obs"):
        venv.reset()
    venv.core.obs.setflags(write=True)
    # numpy lets Python reinterpret an array's data in place; the batch then refuses to write it.
    venv.core.executed.dtype = np.float32
    with pytest.raises(pyshield.StateError, match="executed: its dtype was changed"):
        venv.step(np.zeros((2, 2)))


def test_vector_env_rejects_bad_actions_with_the_expected_shape() -> None:
    venv = pyshield.VectorEnv("case1", num_envs=4, seed=0)
    venv.reset()
    with pytest.raises(
        pyshield.InputError, match=r"expected an array of shape \(4, 2\), got shape \(4, 3\)"
    ):
        venv.step(np.zeros((4, 3)))
    bad = np.zeros((4, 2))
    bad[2, 1] = np.inf
    with pytest.raises(ValueError, match="row 2, column 1"):
        venv.step(bad)
    # Nothing was stepped by the failed calls.
    assert venv.step(np.zeros((4, 2)))[0][0, -1] == pytest.approx(299 / 300)
    with pytest.raises(pyshield.ParameterError):
        pyshield.VectorEnv("case1", num_envs=0)
    with pytest.raises(pyshield.ParameterError):
        pyshield.VectorEnv("case1", num_envs=2, threads=0)


def test_vector_env_step_releases_the_gil() -> None:
    venv = pyshield.VectorEnv("case2", num_envs=32768, seed=0, shield="exact", threads=1)
    venv.reset()
    actions = np.zeros((32768, 2))
    ticks = 0
    stop = threading.Event()

    def count() -> None:
        nonlocal ticks
        while not stop.is_set():
            ticks += 1
            time.sleep(0.0002)  # releases the GIL, so the main thread can always take it back

    old = sys.getswitchinterval()
    # No forced switches: the counter can only run while the main thread releases the GIL.
    sys.setswitchinterval(100.0)
    worker = threading.Thread(target=count)
    try:
        worker.start()
        time.sleep(0.01)
        before = ticks
        # The Rust call alone: numpy may release the GIL in the Python wrapper's array copies.
        venv.core.step(actions)
        during = ticks - before
    finally:
        stop.set()
        sys.setswitchinterval(old)
        worker.join()
    assert during >= 5, f"only {during} ticks of another thread during VectorEnv.step"


# -- rollout --------------------------------------------------------------------------------


def test_rollout_returns_the_cli_summary(shieldsim) -> None:
    import json
    import subprocess

    args = [
        "--scenario",
        "case2",
        "--episodes",
        "40",
        "--policy",
        "goal",
        "--shield",
        "cbf-qp",
        "--seed",
        "3",
        "--threads",
        "2",
    ]
    cli = json.loads(
        subprocess.run(
            [str(shieldsim), "rollout", *args, "--json"], capture_output=True, text=True, check=True
        ).stdout
    )
    py = pyshield.rollout(
        "case2", episodes=40, policy="goal", shield="cbf-qp", seed=3, threads=2, per_episode=True
    )
    timing = {"steps_per_second", "wall_seconds"}
    assert set(py) - {"episodes_stats"} == set(cli)
    assert {k: v for k, v in py.items() if k not in timing | {"episodes_stats"}} == {
        k: v for k, v in cli.items() if k not in timing
    }
    assert len(py["episodes_stats"]) == 40
    assert sum(e["satisfied"] for e in py["episodes_stats"]) == round(py["satisfaction_rate"] * 40)
    # Neither a built-in policy nor a policy file: the message lists the built-in ones.
    with pytest.raises(pyshield.PolicyFileError, match="not a built-in policy .*adversarial"):
        pyshield.rollout(policy="smart")


# -- Stable-Baselines3 ------------------------------------------------------------------------


def test_sb3_adapter_follows_vecenv_conventions() -> None:
    from pyshield.sb3 import VecEnvAdapter
    from stable_baselines3.common.vec_env import VecEnv

    venv = VecEnvAdapter("case1", num_envs=3, seed=5)
    assert isinstance(venv, VecEnv)
    venv.seed(5)
    obs = venv.reset()
    assert obs.shape == (3, 11) and venv.reset_infos == [{}, {}, {}]
    actions = np.zeros((3, 2), dtype=np.float32)
    for step in range(1, 301):
        venv.step_async(actions)
        obs, rewards, dones, infos = venv.step_wait()
        assert rewards.dtype == np.float32 and len(infos) == 3
        assert dones.all() == (step == 300)
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"][-1] == 0.0
        assert info["episode"]["l"] == 300
        # The monitor's verdict, consistent with the sign of its robustness.
        rho = info["robustness"]
        assert bool(info["satisfied"]) == (rho > 0.0) or rho == 0.0
    # Same-step reset: the returned observations start the next episodes.
    np.testing.assert_array_equal(obs[:, -1], 1.0)
    assert venv.core.episode(0) == 1
    assert venv.env_is_wrapped(object) == [False] * 3
    assert venv.get_attr("u_max") == [venv.u_max] * 3
