"""MCAP logs of `shieldsim rollout --mcap`, read back with the official `mcap` package."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

TOPICS = {
    "/scene": "foxglove.SceneUpdate",
    "/agent": "shieldsim.Agent",
    "/targets": "shieldsim.Targets",
    "/shield": "shieldsim.Shield",
}


def test_rollout_writes_an_mcap_file_foxglove_can_open(shieldsim: Path, tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    subprocess.run(
        [
            str(shieldsim),
            "rollout",
            "--scenario",
            "case2",
            "--episodes",
            "5",
            "--mcap",
            str(out),
            "--mcap-episodes",
            "2",
            "--json",
        ],
        check=True,
        capture_output=True,
    )
    with out.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(TOPICS)
        for topic, schema in TOPICS.items():
            ch = channels[topic]
            assert ch.message_encoding == "json"
            assert summary.schemas[ch.schema_id].name == schema
            assert summary.schemas[ch.schema_id].encoding == "jsonschema"
            # Two episodes of 300 steps each.
            assert summary.statistics.channel_message_counts[ch.id] == 600
        scene = None
        episodes = set()
        last_time = -1
        for _schema, channel, message in reader.iter_messages(topics=["/scene", "/shield"]):
            assert message.log_time >= last_time
            last_time = message.log_time
            data = json.loads(message.data)
            if channel.topic == "/scene" and scene is None:
                scene = data
            if channel.topic == "/shield":
                episodes.add(data["episode"])
                assert data["feasible"] is True
        assert episodes == {0, 1}
        ids = {e["id"] for e in scene["entities"]}
        assert ids == {"goal", "target1", "target2", "charger", "agent"}
        agent = next(e for e in scene["entities"] if e["id"] == "agent")
        assert agent["frame_id"] == "world" and len(agent["spheres"]) == 1
        cylinders = [e for e in scene["entities"] if e["cylinders"]]
        assert len(cylinders) == 4  # the goal and three discs


def test_an_interrupted_log_is_readable_up_to_its_last_chunk(
    shieldsim: Path, tmp_path: Path
) -> None:
    """A file cut short (a killed run) still yields its complete chunks to a streaming reader."""
    out = tmp_path / "full.mcap"
    subprocess.run(
        [
            str(shieldsim),
            "rollout",
            "--scenario",
            "case1",
            "--episodes",
            "8",
            "--mcap",
            str(out),
            "--mcap-episodes",
            "8",
        ],
        check=True,
        capture_output=True,
    )
    data = out.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    messages = 0
    with cut.open("rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Message):
                    messages += 1
        except Exception as e:  # the reader stops at the cut; what came before must be read
            print(f"stream ends: {type(e).__name__}: {e}")
    # 8 episodes x 300 steps x 4 channels, two thirds of the bytes: most chunks are whole.
    assert messages > 1000, messages


def test_the_scene_track_holds_the_last_300_steps(shieldsim: Path, tmp_path: Path) -> None:
    """Every /scene message carries the agent's track; past 300 steps it is the last 300, so a
    log grows linearly with the episode's length."""
    case1 = (Path(__file__).resolve().parents[2] / "scenarios" / "case1.toml").read_text()
    assert "horizon = 300" in case1
    scenario = tmp_path / "long.toml"
    scenario.write_text(case1.replace("horizon = 300", "horizon = 450"))
    out = tmp_path / "long.mcap"
    subprocess.run(
        [
            str(shieldsim),
            "rollout",
            "--scenario",
            str(scenario),
            "--episodes",
            "1",
            "--mcap",
            str(out),
        ],
        check=True,
        capture_output=True,
    )
    with out.open("rb") as f:
        tracks = []
        agents = []
        for _, channel, message in make_reader(f).iter_messages(topics=["/scene", "/agent"]):
            data = json.loads(message.data)
            if channel.topic == "/agent":
                agents.append((data["x"], data["y"]))
                continue
            agent = next(e for e in data["entities"] if e["id"] == "agent")
            tracks.append([(p["x"], p["y"]) for p in agent["lines"][0]["points"]])
    assert len(tracks) == len(agents) == 450
    assert [len(t) for t in tracks[:3]] == [1, 2, 3]
    assert len(tracks[299]) == 300 and len(tracks[300]) == 300 and len(tracks[-1]) == 300
    # The track ends at the agent, and is its positions of the last 300 steps.
    assert tracks[-1] == agents[-300:]
    assert tracks[120] == agents[:121]


def _messages(path: Path) -> list[tuple[str, int, bytes]]:
    """Every message of an MCAP file as (topic, log time, payload), in file order."""
    with path.open("rb") as f:
        reader = make_reader(f)
        return [(c.topic, m.log_time, m.data) for _s, c, m in reader.iter_messages()]


def _channels(path: Path) -> dict[str, str]:
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        return {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}


def test_python_rollout_writes_the_clis_log(shieldsim: Path, tmp_path: Path) -> None:
    import pyshield

    cli, py = tmp_path / "cli.mcap", tmp_path / "py.mcap"
    args = ["--scenario", "case1", "--episodes", "4", "--seed", "3", "--threads", "2"]
    subprocess.run(
        [str(shieldsim), "rollout", *args, "--mcap", str(cli), "--mcap-episodes", "2", "--json"],
        check=True,
        capture_output=True,
    )
    pyshield.rollout("case1", episodes=4, seed=3, threads=2, mcap=py, mcap_episodes=2)
    assert _channels(py) == _channels(cli) == TOPICS
    # The same episodes, message for message.
    assert _messages(py) == _messages(cli)


def test_a_python_env_writes_its_episodes_to_mcap(tmp_path: Path) -> None:
    import numpy as np
    import pyshield

    path = tmp_path / "env.mcap"
    env = pyshield.ShieldedEnv("case1", record_mcap=path)
    rng = np.random.default_rng(0)
    for episode in range(2):
        env.reset(seed=5 if episode == 0 else None)
        truncated = False
        while not truncated:
            _obs, _r, _term, truncated, _info = env.step(rng.uniform(-1, 1, 2))
    env.close()
    assert _channels(path) == TOPICS
    messages = _messages(path)
    counts = {topic: sum(1 for t, _, _ in messages if t == topic) for topic in TOPICS}
    assert counts == {topic: 600 for topic in TOPICS}  # two episodes of 300 steps
    shield = [json.loads(d) for t, _, d in messages if t == "/shield"]
    assert {s["episode"] for s in shield} == {0, 1}
    times = [time for _, time, _ in messages]
    assert times == sorted(times)


def test_the_agent_channel_logs_the_executed_action_without_a_shield(tmp_path: Path) -> None:
    """With no shield the learner's action is still held to `u_max` before it runs; `/agent`
    logs what ran (the info's `u`), not the learner's request."""
    import numpy as np
    import pyshield

    path = tmp_path / "none.mcap"
    env = pyshield.ShieldedEnv("case1", shield="none", record_mcap=path)
    env.reset(seed=2)
    executed = []
    truncated = False
    while not truncated:
        _obs, _r, _term, truncated, info = env.step(np.array([1.0, 1.0], dtype=np.float32))
        executed.append(info["u"])
    env.close()
    agent = [json.loads(d) for t, _, d in _messages(path) if t == "/agent"]
    assert len(agent) == len(executed) == 300
    for logged, u in zip(agent, executed, strict=True):
        assert np.linalg.norm(logged["action"]) <= env.u_max * (1 + 1e-12)
        assert np.allclose(logged["action"], u, rtol=0, atol=1e-15)
        assert np.linalg.norm(logged["u_rl"]) > env.u_max  # the request was beyond the bound


def test_the_tests_take_the_release_cli_when_both_builds_exist(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from conftest import find_shieldsim

    monkeypatch.delenv("SHIELDSIM", raising=False)
    for profile in ("debug", "release"):
        p = tmp_path / "target" / profile / "shieldsim"
        p.parent.mkdir(parents=True)
        p.write_text("#!/bin/sh\n")
        p.chmod(0o755)
    assert find_shieldsim(tmp_path) == tmp_path / "target" / "release" / "shieldsim"
    (tmp_path / "target" / "release" / "shieldsim").unlink()
    assert find_shieldsim(tmp_path) == tmp_path / "target" / "debug" / "shieldsim"
