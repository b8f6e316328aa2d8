"""MCAP logs of `shieldsim rollout --mcap`, read back with the official `mcap` package."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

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
