"""The installed wheel: its layout, its stubs, and the rule that pyshield imports no SB3."""

from __future__ import annotations

import subprocess
import sys
from importlib import resources

import pyshield


def test_the_wheel_ships_stubs_and_py_typed() -> None:
    files = {p.name for p in resources.files("pyshield").iterdir()}
    assert {"__init__.py", "_pyshield.pyi", "py.typed"} <= files
    assert pyshield.__version__.count(".") == 2


def test_stubtest_finds_the_stubs_exact(tmp_path) -> None:
    # Run outside the source tree so the installed package is the one checked.
    run = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "pyshield"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Success" in run.stdout


def test_importing_pyshield_does_not_import_stable_baselines3() -> None:
    code = "import sys, pyshield; print('stable_baselines3' in sys.modules, 'torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_every_exception_is_under_pyshield_error() -> None:
    names = [n for n in pyshield.__all__ if n.endswith("Error")]
    assert len(names) == 12
    for n in names:
        cls = getattr(pyshield, n)
        assert issubclass(cls, pyshield.PyShieldError)
        assert issubclass(cls, (ValueError, RuntimeError)) or cls is pyshield.PyShieldError
