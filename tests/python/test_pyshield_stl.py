"""The STL API of the installed wheel: the same values as the Rust monitor, typed errors."""

from __future__ import annotations

import csv
import subprocess

import numpy as np
import pyshield
import pytest
from conftest import REPO

FIXTURE = REPO / "tests" / "fixtures" / "rng20240601.csv"
# The STL issue's acceptance formulas and their exact values at t = 0 on the fixture.
CASES = {
    "G[0,210] F[0,90] (x <= 1 | y >= 2)": 2.9109162750011652,
    (
        "F[0,60] G[0,10] (x >= 0) & F[150,180] G[0,10] (y >= 0) & G[0,190] F[0,110] (x - y <= 0.5)"
    ): -0.7744169085039386,
    "(x >= 0) U[0,50] (y >= 0)": 0.4693207943802901,
}


@pytest.fixture(scope="module")
def trace() -> dict[str, np.ndarray]:
    with FIXTURE.open() as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in ("x", "y")}


@pytest.mark.parametrize("text", CASES)
def test_values_at_zero_equal_the_rust_results(text: str, trace: dict[str, np.ndarray]) -> None:
    phi = pyshield.parse(text)
    want = CASES[text]
    assert phi.robustness_at(trace, 0) == pytest.approx(want, abs=1e-12)
    rho = phi.robustness(trace)
    assert rho.dtype == np.float64
    assert rho.shape == (len(trace["x"]) - phi.horizon,)
    assert rho[0] == pytest.approx(want, abs=1e-12)
    assert phi.satisfied_at(trace, 0) == (want > 0)
    sat = phi.satisfied(trace)
    assert sat.dtype == np.bool_ and sat.shape == rho.shape
    # Satisfaction agrees with the robustness sign wherever that is not zero.
    nz = rho != 0
    np.testing.assert_array_equal(sat[nz], rho[nz] > 0)


@pytest.mark.parametrize("text", CASES)
def test_python_equals_the_cli_on_the_whole_trace(
    text: str, trace: dict[str, np.ndarray], shieldsim
) -> None:
    out = subprocess.run(
        [str(shieldsim), "robustness", text, "--trace", str(FIXTURE), "--truncate"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    # One value per line, printed as the shortest text that reads back to the same float.
    cli = np.array([float(line) for line in out.split()], dtype=np.float64)
    py = pyshield.parse(text).robustness(trace, truncate=True)
    np.testing.assert_array_equal(py, cli)


def test_two_d_array_with_names_equals_the_mapping(trace: dict[str, np.ndarray]) -> None:
    phi = pyshield.parse("G[0,5] (x - y <= 1)")
    stacked = np.stack([trace["y"], trace["x"]], axis=1)  # columns in another order
    np.testing.assert_array_equal(phi.robustness(stacked, names=["y", "x"]), phi.robustness(trace))
    # Lists and integer arrays are converted; extra signals are ignored.
    assert phi.robustness_at({"x": [0, 0, 0, 0, 0, 0], "y": [0] * 6, "z": [1] * 6}, 0) == 1.0


def test_formula_text_horizon_signals_and_equality() -> None:
    phi = pyshield.parse("F[0, 5]   (speed>3)")
    assert phi.horizon == 5
    assert phi.signals == ["speed"]
    assert str(phi) == "F[0,5] (speed > 3)"
    assert phi == pyshield.parse(str(phi)) and hash(phi) == hash(pyshield.parse(str(phi)))
    assert phi.text == "F[0, 5]   (speed>3)"
    assert "F[0,5]" in repr(phi)


def test_syntax_error_is_a_value_error_with_caret_and_span() -> None:
    with pytest.raises(pyshield.STLSyntaxError) as info:
        pyshield.parse("G[0,10 x > 0")
    e = info.value
    assert isinstance(e, ValueError) and isinstance(e, pyshield.PyShieldError)
    assert (e.start, e.end, e.line, e.column) == (7, 8, 1, 8)
    assert e.expected == ["']'"]
    assert "^" in str(e) and "expected ']'" in str(e)
    assert e.source == "G[0,10 x > 0"


def test_syntax_error_span_counts_characters_not_bytes() -> None:
    text = "G[0,1] (é > 0) & ?"
    with pytest.raises(pyshield.STLSyntaxError) as info:
        pyshield.parse(text)
    e = info.value
    assert text[e.start] in "é?", (e.start, text)
    assert e.column == e.start + 1


@pytest.mark.parametrize(
    ("signals", "kwargs", "message"),
    [
        ({"y": [1.0, 2.0]}, {}, "unknown signal 'x'"),
        ({"x": [1.0, 2.0], "y": [1.0]}, {}, "samples"),
        ({"x": [1.0, float("nan")]}, {}, "non-finite"),
        (np.zeros((4, 3)), {"names": ["x", "y"]}, "expected an array of shape (N, 2)"),
        (np.zeros((4, 2)), {}, "names="),
        ({"x": np.zeros((2, 2))}, {}, "expected an array of shape (N,)"),
        ({"x": ["a", "b"]}, {}, "float64"),
    ],
)
def test_bad_signals_raise_value_errors_that_say_what(signals, kwargs, message: str) -> None:
    phi = pyshield.parse("x >= 0")
    with pytest.raises(ValueError, match=None) as info:
        phi.robustness(signals, **kwargs)
    assert isinstance(info.value, pyshield.PyShieldError)
    assert message in str(info.value)


def test_too_short_trace_strict_versus_truncated() -> None:
    phi = pyshield.parse("F[0,10] (x > 0)")
    with pytest.raises(pyshield.STLError, match="trace too short"):
        phi.robustness_at({"x": [1.0] * 5}, 0)
    assert phi.robustness_at({"x": [1.0] * 5}, 0, truncate=True) == 1.0
    with pytest.raises(pyshield.STLError, match="outside the trace"):
        phi.robustness_at({"x": [1.0] * 5}, 9, truncate=True)
    with pytest.raises(pyshield.InputError, match="t = -1: a time is a sample index"):
        phi.robustness_at({"x": [1.0] * 5}, -1, truncate=True)
    with pytest.raises(pyshield.STLError, match="truncate=True"):
        phi.satisfied_at({"x": [1.0] * 5}, 0)


def test_a_signal_name_given_twice_is_refused() -> None:
    phi = pyshield.parse("x > 0")
    with pytest.raises(pyshield.STLError, match="signal 'x' is given twice"):
        pyshield.OnlineMonitor(phi, ["x", "x"])
    with pytest.raises(pyshield.STLError, match="signal 'x' is given twice"):
        phi.robustness(np.zeros((5, 2)), names=["x", "x"])


def test_online_monitor_gives_the_offline_verdicts(trace: dict[str, np.ndarray]) -> None:
    text = "G[0,20] F[0,5] (x >= -1)"
    phi = pyshield.parse(text)
    n = 200
    sig = {k: v[:n] for k, v in trace.items()}
    rho = phi.robustness(sig, truncate=True)
    sat = phi.satisfied(sig, truncate=True)
    mon = pyshield.OnlineMonitor(text, ["x", "y"])
    verdicts = []
    for i in range(n):
        verdicts += mon.push([sig["x"][i], sig["y"][i]])
    assert mon.samples == n
    assert len(verdicts) == n - phi.horizon
    verdicts += mon.finish()
    assert [v.t for v in verdicts] == list(range(n))
    np.testing.assert_array_equal([v.robustness for v in verdicts], rho)
    np.testing.assert_array_equal([v.satisfied for v in verdicts], sat)
    with pytest.raises(pyshield.StateError):
        mon.push([0.0, 0.0])
    with pytest.raises(pyshield.InputError, match=r"shape \(2,\)"):
        pyshield.OnlineMonitor(phi, ["x", "y"]).push([1.0])


def test_a_formula_reused_with_other_signals_and_from_threads_gives_the_same_values() -> None:
    from concurrent.futures import ThreadPoolExecutor

    f = pyshield.parse("G[0,20] F[0,9] (x <= 1 | y >= 2)")
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=3000), rng.normal(size=3000)
    xy = f.robustness({"x": a, "y": b}, truncate=True)
    # The kept monitor is for (x, y): signals named the other way round need another one.
    yx = f.robustness({"y": a, "x": b}, truncate=True)
    np.testing.assert_array_equal(yx, f.robustness({"x": b, "y": a}, truncate=True))
    assert not np.array_equal(xy, yx)
    # Calls from several threads at once (the GIL released during each) agree with one alone.
    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(lambda _: f.robustness({"x": a, "y": b}, truncate=True), range(16)))
    for r in results:
        np.testing.assert_array_equal(r, xy)
    # A non-contiguous view is read as its values.
    wide = np.stack([a, b], axis=1)
    np.testing.assert_array_equal(
        f.robustness({"x": wide[:, 0], "y": wide[:, 1]}, truncate=True), xy
    )


def misaligned(values: np.ndarray) -> np.ndarray:
    """A float64 copy of `values` at an odd byte offset: contiguous, but not aligned."""
    raw = np.zeros(values.size * 8 + 1, dtype=np.uint8)
    out = raw[1:].view(np.float64).reshape(values.shape)
    out[...] = values
    assert not out.flags.aligned and out.flags.c_contiguous
    return out


def test_misaligned_arrays_are_read_as_aligned_ones_are() -> None:
    """numpy hands a contiguous float64 array back as it is even when it is not aligned, and
    Rust reads no slice from it: such signals are copied, and give the aligned values."""
    f = pyshield.Formula("G[0,2] (x >= 0.5) | F[0,3] (y <= 0.2)")
    rng = np.random.default_rng(3)
    x, y = rng.uniform(size=20), rng.uniform(size=20)
    expected = f.robustness({"x": x, "y": y})
    np.testing.assert_array_equal(f.robustness({"x": misaligned(x), "y": misaligned(y)}), expected)
    np.testing.assert_array_equal(
        f.robustness(misaligned(np.stack([x, y], axis=1)), names=["x", "y"]), expected
    )
    np.testing.assert_array_equal(
        f.satisfied({"x": misaligned(x), "y": y}), f.satisfied({"x": x, "y": y})
    )
