"""Shared fixtures for the Python-side tests: where the `shieldsim` CLI is."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def find_shieldsim(repo: Path = REPO) -> Path | None:
    """`$SHIELDSIM`, else `<repo>/target/release/shieldsim` (what `scripts/test.sh` builds,
    and the one to time), else `<repo>/target/debug/shieldsim`."""
    env = os.environ.get("SHIELDSIM")
    if env:
        p = Path(env)
        return p if p.is_file() and os.access(p, os.X_OK) else None
    for profile in ("release", "debug"):
        p = repo / "target" / profile / "shieldsim"
        if p.is_file() and os.access(p, os.X_OK):
            return p
    return None


@pytest.fixture(scope="session")
def shieldsim() -> Path:
    p = find_shieldsim()
    if p is None:
        env = os.environ.get("SHIELDSIM")
        where = (
            f"SHIELDSIM={env!r} is not an executable file"
            if env
            else f"neither {REPO}/target/release/shieldsim nor {REPO}/target/debug/shieldsim exists"
        )
        pytest.fail(
            f"shieldsim binary not found: {where}. Build it with `cargo build --release -p sim` "
            "or point SHIELDSIM at it.",
            pytrace=False,
        )
    return p


@pytest.fixture(autouse=True)
def sb3_logs_in_tmp_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Stable-Baselines3 makes a log folder `SB3-<date>` in the system's temporary folder at
    every `learn` without a log folder, and leaves it there. Point it (and the training
    examples, which inherit the environment) at the test's own temporary folder."""
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3"))
