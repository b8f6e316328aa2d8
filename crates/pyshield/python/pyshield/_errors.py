"""The exceptions of pyshield: one tree under :class:`PyShieldError`.

Errors about what a caller passed in subclass :class:`ValueError` as well, so code that
already catches ``ValueError`` keeps working; errors of a run subclass :class:`RuntimeError`.
"""

from __future__ import annotations

import operator


class PyShieldError(Exception):
    """Base class of every error raised by pyshield."""


class STLSyntaxError(PyShieldError, ValueError):
    """A formula text could not be parsed.

    ``str(err)`` holds the message and the source line with a caret under the offending part.
    """

    source: str
    """The formula text."""
    start: int
    """Index of the first offending character in :attr:`source`."""
    end: int
    """Index one past the last offending character (``== start`` at the end of the text)."""
    line: int
    """1-based line of :attr:`start`."""
    column: int
    """1-based column (in characters) of :attr:`start`."""
    reason: str
    """The message alone, without the caret diagnostic."""
    expected: list[str]
    """What the parser would have accepted at the error, as shown to users."""


class STLError(PyShieldError, ValueError):
    """A formula could not be evaluated on the given signals (unknown or missing signal,
    mismatched lengths, non-finite sample, a trace shorter than the formula's horizon, ...)."""


class SpecError(PyShieldError, ValueError):
    """A specification the shield cannot enforce, or that names an unknown region, or that the
    exact shield's proof does not cover (ask for ``guarantee="best-effort"`` to run it anyway).

    :attr:`start` and :attr:`end` locate the offending part of the specification text when
    known, else they are ``None``; :attr:`limitations` lists the conditions of the proof it
    breaks (empty for the other errors).
    """

    start: int | None
    end: int | None
    limitations: list[str] = []


class ParameterError(PyShieldError, ValueError):
    """A parameter out of range (``u_max``, ``d_max``, a region radius, a thread count, ...)."""


class ScenarioError(PyShieldError, ValueError):
    """A scenario file that cannot be used: where (:attr:`origin`, :attr:`line`,
    :attr:`column`) and why."""

    origin: str
    """The file, or ``<preset NAME>``."""
    line: int
    """1-based line; 0 when the error is about the whole file (it cannot be read)."""
    column: int
    """1-based column; 0 with :attr:`line`."""


class PolicyFileError(PyShieldError, ValueError):
    """A policy file that cannot be used (unreadable, truncated, wrong shapes or dtype, missing
    metadata, NaN weights), or one that does not fit the scenario: which file and why."""

    path: str
    """The file (empty when the policy came without one)."""
    reason: str
    """Why, without the file name."""


class ExportError(PyShieldError, ValueError):
    """A model that :func:`pyshield.export_policy` cannot write as an MLP policy file (another
    algorithm or network, a wrong observation size, a network that does not reproduce the
    learner's actions), and why."""


class InputError(PyShieldError, ValueError):
    """An array of the wrong shape or dtype, or a NaN or infinite input (state, action,
    target position). The message names the input and the expected shape."""


class InfeasibleStartError(PyShieldError, RuntimeError):
    """No start state from which the task can be guaranteed was found."""


class SolverError(PyShieldError, RuntimeError):
    """The QP solver did not return a solution."""


class StateError(PyShieldError, RuntimeError):
    """A method called in the wrong state (a shield stepped before ``reset``, a finished
    online monitor fed a sample, an environment stepped before ``reset``)."""


__all__ = [
    "InfeasibleStartError",
    "InputError",
    "ParameterError",
    "PyShieldError",
    "STLError",
    "STLSyntaxError",
    "ScenarioError",
    "SolverError",
    "SpecError",
    "StateError",
]


#: The largest value of a seed (they are 64-bit).
SEED_MAX = 2**64 - 1


def integer(name: str, value: object, lo: int = 0, hi: int = SEED_MAX) -> int:
    """``value`` as an ``int`` in ``[lo, hi]``; else a :class:`ParameterError` that names it
    (not the ``OverflowError`` or ``TypeError`` the conversion to Rust would raise)."""
    if isinstance(value, bool):
        raise ParameterError(f"{name}: expected an integer, got a bool")
    try:
        v = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise ParameterError(
            f"{name}: expected an integer, got {type(value).__name__} {value!r}"
        ) from None
    if not lo <= v <= hi:
        raise ParameterError(f"{name} = {v} must be in [{lo}, {hi}]")
    return v
