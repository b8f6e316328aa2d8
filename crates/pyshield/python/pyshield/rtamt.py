"""RTAMT's discrete-time specification API over pyshield's monitors: replace ``import rtamt``
with ``from pyshield import rtamt`` and the same program runs, hundreds of times faster.

::

    from pyshield import rtamt

    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("a", "float")
    spec.declare_var("b", "float")
    spec.spec = "eventually[0,1] (a >= b)"
    spec.parse()
    spec.pastify()
    spec.update(0, [("a", 100.0), ("b", 20.0)])   # 80.0, as RTAMT

What it covers (docs/rtamt.md has the whole list and the differences):

* ``declare_var``, ``declare_const``, ``set_var_io_type``, the ``spec`` text with an optional
  ``out =`` in front, ``name``, ``unit`` (the unit of bounds written without one),
  ``set_sampling_period(value, unit, tolerance)`` and ``sampling_violation_counter``;
* ``parse()``: RTAMT's syntax (``[a:b]`` or ``[a,b]`` bounds in time, the words and the
  short forms) with RTAMT's meaning of ``until``, ``since`` and ``unless``;
* ``evaluate(dataset)`` offline, with ``dataset = {"time": [...], "a": [...], ...}``, giving
  ``[[time, robustness], ...]`` as RTAMT's offline discrete-time monitor does (windows cut at
  the trace's end);
* ``pastify()`` and ``update(time, [(name, value), ...])`` online: the past-time form of the
  specification evaluated at each sample, as RTAMT's online monitor reports it.

``StlDenseTimeSpecification`` does the same over irregular samples (``evaluate`` and
``update`` with ``[name, [[time, value], ...]]``).

Not covered: RTAMT's ``iff``/``xor`` (their robustness ``-|a - b|`` is not a robustness of the
connective; the error says what to write instead), ``==`` and ``!==``, IA-STL semantics.
"""

from __future__ import annotations

import bisect
import logging
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from . import _pyshield

__all__ = [
    "RTAMTException",
    "StlDenseTimeSpecification",
    "StlDiscreteTimeOfflineSpecification",
    "StlDiscreteTimeSpecification",
]

_UNITS = ("s", "ms", "us", "ns")
_TYPES = ("float", "int", "long", "complex", "bool", "real")
_IO = ("input", "output", "internal")
# The first future-time operator RTAMT's online monitor meets, as it names it.
_ONLINE_REFUSAL = [
    (
        re.compile(r"\b(always|G)\s*\["),
        "Bounded always operator not implemented in STL online monitor.",
    ),
    (
        re.compile(r"\b(eventually|F)\s*\["),
        "Bounded eventually operator not implemented in STL online monitor.",
    ),
    (
        re.compile(r"\b(until|U)\s*\["),
        "Bounded until operator not implemented in STL online monitor.",
    ),
    (
        re.compile(r"\b(always|G)\b"),
        "Always operator is not implemented in the STL online monitor.",
    ),
    (
        re.compile(r"\b(eventually|F)\b"),
        "Eventually operator is not implemented in the STL online monitor.",
    ),
    (re.compile(r"\b(until|U)\b"), "Until operator is not implemented in the STL online monitor."),
    (re.compile(r"\b(next|X)\b"), "Next operator not implemented in STL online monitor."),
    (re.compile(r"\bs_next\b"), "Strong Next operator not implemented in STL online monitor."),
]


class RTAMTException(Exception):
    """An error of the specification, with RTAMT's name; ``str()`` is RTAMT's form,
    ``"RTAMT Exception: <message> "`` (the trailing space included)."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message

    def __str__(self) -> str:
        return f"RTAMT Exception: {self.message} "


class StlDiscreteTimeSpecification:
    """RTAMT's ``StlDiscreteTimeSpecification``: offline ``evaluate`` and online ``update``
    (after ``pastify``) of a discrete-time STL specification."""

    #: RTAMT's discrete until and since leave the left side out at the witness.
    _DISCRETE_UNTIL = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.name = "STL Specification"
        self.spec = ""
        self.unit = "s"
        self.sampling_violation_counter = 0
        self._vars: dict[str, str] = {}
        self._io: dict[str, str] = {}
        self._consts: dict[str, float] = {}
        self._period = (1.0, "s", 0.1)
        self._formula: _pyshield.Formula | None = None
        self._out: str | None = None
        self._online: _pyshield.OnlineMonitor | None = None
        self._pastified: _pyshield.Formula | None = None
        self._previous: float | None = None
        self._spec_text = ""
        self._deferred: RTAMTException | None = None

    # -- declarations -------------------------------------------------------------------------

    def declare_var(self, name: str, var_type: str = "float") -> None:
        if var_type not in _TYPES:
            raise RTAMTException(f"declare_var: unknown type {var_type!r} for {name!r}")
        self._vars[name] = var_type

    def declare_const(self, name: str, var_type: str, value: Any) -> None:
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        if not math.isfinite(number):
            raise RTAMTException(f"declare_const: {name!r} = {value!r} is not a finite number")
        self._consts[name] = number

    def set_var_io_type(self, name: str, io_type: str) -> None:
        if io_type not in _IO:
            raise RTAMTException(f"set_var_io_type: unknown io type {io_type!r}")
        if name not in self._vars:
            raise RTAMTException(f"set_var_io_type: variable {name!r} was not declared")
        self._io[name] = io_type

    def set_sampling_period(
        self, sampling_period: float = 1, unit: str = "s", tolerance: float = 0.1
    ) -> None:
        if unit not in _UNITS:
            raise RTAMTException(f"set_sampling_period: unknown unit {unit!r}")
        try:
            value, tol = float(sampling_period), float(tolerance)
        except (TypeError, ValueError):
            raise RTAMTException(
                f"set_sampling_period: {sampling_period!r}, {tolerance!r} are not numbers"
            ) from None
        if not (math.isfinite(value) and value > 0):
            raise RTAMTException(f"set_sampling_period: {sampling_period!r} is not a period")
        if not 0.0 <= tol <= 1.0:
            raise RTAMTException("Tolerance must be in [0,1]")
        self._period = (value, unit, tol)

    def get_sampling_period(self) -> float:
        """The sampling period in seconds."""
        value, unit, _ = self._period
        return value * _seconds(unit)

    # -- parsing ------------------------------------------------------------------------------

    def parse(self) -> None:
        """Parses ``spec`` (``out = ...`` or a bare formula) in RTAMT's syntax and meaning."""
        if self.unit not in _UNITS:
            raise RTAMTException(f"unit: unknown unit {self.unit!r}")
        if not isinstance(self.spec, str):
            raise RTAMTException(f"spec: {self.spec!r} is not a specification text")
        text = self.spec.strip()
        out = re.match(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=(?!=)\s*", text)
        self._out = None
        if out:
            self._out = out.group(1)
            text = text[out.end() :]
        for name, value in self._consts.items():
            text = re.sub(rf"\b{re.escape(name)}\b", repr(value), text)
        self._spec_text = text
        self._deferred = None
        try:
            formula = _pyshield.parse(
                text, sampling_period=self.get_sampling_period(), unit=self.unit, rtamt=True
            )
            if not self._DISCRETE_UNTIL:
                # Dense time: RTAMT's dense until and since ask the left side at the witness
                # too, as this crate's do; the RTAMT reading above only vets the text.
                formula = _pyshield.parse(
                    text, sampling_period=self.get_sampling_period(), unit=self.unit
                )
        except Exception as e:  # a syntax error, a bound between two samples, ...
            if "whole number of sampling periods" not in str(e):
                raise RTAMTException(str(e)) from e
            # RTAMT turns bounds into steps when it builds a monitor, so this error comes
            # from evaluate() or update(), after any other error those find first.
            self._deferred = RTAMTException(
                "The operator bound must be a multiple of the sampling period"
            )
            try:  # the rest of the specification, read with bounds of 1 ns steps
                formula = _pyshield.parse(text, sampling_period=1e-9, unit="ns", rtamt=True)
            except Exception:
                raise self._deferred from e
        # As RTAMT: an undeclared name is declared a float, with a warning.
        for s in [*formula.signals, *([self._out] if self._out else [])]:
            if s not in self._vars:
                logging.warning(
                    "The variable %s is not explicitly declared. It is implicitly declared as "
                    "a variable of type float",
                    s,
                )
                self._vars[s] = "float"
        self._formula = formula
        self._pastified = None
        self.reset()

    def pastify(self) -> None:
        """Turns the specification into its past-time form, for ``update``."""
        formula = self._parsed()
        try:
            self._pastified = formula.pastify()
        except Exception as e:
            raise RTAMTException(str(e)) from e
        self.reset()

    def reset(self) -> None:
        """Forgets the samples ``update`` has seen."""
        self._online = None
        self._previous = None
        self.sampling_violation_counter = 0

    def _parsed(self) -> _pyshield.Formula:
        if self._formula is None:
            raise RTAMTException("The specification is not parsed: call parse() first")
        if self._deferred is not None:
            raise self._deferred
        return self._formula

    # -- offline ------------------------------------------------------------------------------

    def evaluate(self, *args: Any, **kwargs: Any) -> list[list[float]]:
        """Offline robustness at every sample of ``dataset`` (``{"time": [...], name: [...]}``):
        ``[[time, rho], ...]``, windows cut at the last sample."""
        formula = self._parsed()
        if len(args) != 1 or not isinstance(args[0], Mapping):
            raise RTAMTException(
                "evaluate: give one dict {'time': [...], 'a': [...], ...} (the discrete-time "
                "form of RTAMT's evaluate)"
            )
        dataset: Mapping[str, Sequence[float]] = args[0]
        if "time" not in dataset or len(dataset["time"]) == 0:
            raise RTAMTException("evaluate: The input does not contain the time field")
        times = list(dataset["time"])
        signals = {}
        for name in formula.signals:
            if name not in dataset:
                raise RTAMTException(f"evaluate: the input has no values for variable {name}")
            try:
                column = np.asarray(dataset[name], dtype=np.float64)
            except (TypeError, ValueError):
                raise RTAMTException(
                    f"evaluate: variable {name} has values that are not numbers"
                ) from None
            if column.shape != (len(times),):
                raise RTAMTException(
                    f"evaluate: variable {name} has {column.size} values for {len(times)} times"
                )
            signals[name] = column
        try:
            if signals:
                rho = formula.robustness(signals, truncate=True)
            else:  # a formula of constants: one value per sample
                rho = formula.robustness({"_": np.zeros(len(times))}, truncate=True)
        except Exception as e:
            raise RTAMTException(str(e)) from e
        return [[t, float(v)] for t, v in zip(times, rho)]

    # -- online -------------------------------------------------------------------------------

    def update(self, *args: Any, **kwargs: Any) -> float:
        """Takes the sample at ``time`` (``update(time, [("a", 1.0), ...])``) and returns the
        robustness of the past-time form at that sample."""
        if len(args) != 2:
            raise RTAMTException("update: give update(time, [(name, value), ...])")
        timestamp, pairs = args
        if self._formula is None:
            raise RTAMTException("The specification is not parsed: call parse() first")
        past = self._pastified
        if past is None and self._formula is not None and self._formula.horizon > 0:
            raise RTAMTException(self._refusal())
        self._parsed()
        if past is None:
            if self._formula is not None and self._formula.horizon > 0 or not self._bounded():
                raise RTAMTException(self._refusal())
            past = self._formula
        assert past is not None
        names = sorted(set(past.signals) | set(self._vars))
        if self._online is None:
            self._online = _pyshield.OnlineMonitor(past, names)
        try:
            stamp = float(timestamp)
        except (TypeError, ValueError):
            raise RTAMTException(f"update: time {timestamp!r} is not a number") from None
        try:
            values = dict(_pairs(pairs))
        except TypeError:
            raise RTAMTException(
                f"update: {pairs!r} is not a list of (name, value) pairs"
            ) from None
        sample = [values.get(n, math.nan) for n in names]
        for n, v in zip(names, sample):
            if n in past.signals and math.isnan(v):
                raise RTAMTException(f"update: no value for variable {n} at time {timestamp}")
        sample = [0.0 if math.isnan(v) else v for v in sample]
        try:
            verdicts = self._online.push(sample)
        except Exception as e:
            raise RTAMTException(str(e)) from e
        value, _, tolerance = self._period
        if self._previous is not None:
            duration = stamp - self._previous
            if duration < value - value * tolerance or duration > value + value * tolerance:
                self.sampling_violation_counter += 1
        self._previous = stamp
        return float(verdicts[-1].robustness) if verdicts else -math.inf

    def _bounded(self) -> bool:
        return self._formula is None or self._formula.bounded_future

    def _refusal(self) -> str:
        # The operator RTAMT's online monitor meets first: the leftmost (the prefix
        # operators' pre-order).
        found = [
            (m.start(), message)
            for pattern, message in _ONLINE_REFUSAL
            if (m := pattern.search(self._spec_text))
        ]
        if found:
            return min(found)[1]
        return "The specification has future-time operators: call pastify() before update()"


#: RTAMT's offline-only name for the same class.
StlDiscreteTimeOfflineSpecification = StlDiscreteTimeSpecification


class StlDenseTimeSpecification(StlDiscreteTimeSpecification):
    """RTAMT's ``StlDenseTimeSpecification``: signals as lists of ``[time, value]`` samples,
    each value holding until the next sample; bounds in time (``unit``, at millisecond
    resolution). ``evaluate(['a', a], ['b', b])`` returns the change points of the robustness
    on the signals' common span; ``update`` takes the next pieces of the signals and returns
    the change points from the first new sample on. Until and since are RTAMT's dense ones:
    the untimed operator over the pieces, and ``F[a,b] q and G[0,a] (p until q)`` with an
    interval."""

    _RESOLUTION = 1e-3  # seconds per step of the bound formula
    _DISCRETE_UNTIL = False

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._history: dict[str, list[tuple[float, float]]] = {}

    def parse(self) -> None:
        saved = self._period
        self._period = (self._RESOLUTION, "s", 0.1)
        try:
            super().parse()
        finally:
            self._period = saved

    def pastify(self) -> None:
        raise RTAMTException("pastify: dense-time specifications are monitored as they are")

    def reset(self) -> None:
        super().reset()
        self._history = {}

    def _dense(self, series: Mapping[str, Sequence[tuple[float, float]]]) -> list[list[float]]:
        formula = self._parsed()
        signals = {}
        for name in formula.signals:
            if name not in series:
                raise RTAMTException(f"the input has no samples of variable {name}")
            try:
                times = [float(t) for t, _ in series[name]]
                values = [float(v) for _, v in series[name]]
            except (TypeError, ValueError):
                raise RTAMTException(
                    f"variable {name}: give a list of [time, value] samples"
                ) from None
            signals[name] = (times, values)
        try:
            rho_t, rho_v = formula.dense_robustness(signals, unit=self._RESOLUTION)
        except Exception as e:
            raise RTAMTException(str(e)) from e
        # Times as the input gave them: whole numbers stay ints where every sample's was one.
        ints = all(isinstance(t, int) for s in series.values() for t, _ in s)
        return [
            [int(t) if ints and float(t).is_integer() else float(t), float(v)]
            for t, v in zip(rho_t, rho_v)
        ]

    @staticmethod
    def _series(args: Sequence[Any]) -> dict[str, list[tuple[float, float]]]:
        out: dict[str, list[tuple[float, float]]] = {}
        for item in args:
            try:
                name, samples = item
                out[str(name)] = [(_time(t), float(v)) for t, v in samples]
            except (TypeError, ValueError):
                raise RTAMTException("give each signal as [name, [[time, value], ...]]") from None
        return out

    def evaluate(self, *args: Any, **kwargs: Any) -> list[list[float]]:
        return self._dense(self._series(args))

    def update(self, *args: Any, **kwargs: Any) -> list[list[float]]:  # type: ignore[override]
        new = self._series(args)
        start = min((s[0][0] for s in new.values() if s), default=math.inf)
        for name, samples in new.items():
            self._history.setdefault(name, []).extend(samples)
        formula = self._parsed()
        if not all(self._history.get(n) for n in formula.signals):
            return []
        out = self._dense(self._history)
        self._forget(formula)
        return [p for p in out if p[0] >= start]

    def _forget(self, formula: _pyshield.Formula) -> None:
        """Drops the samples no later update can read, so that a stream costs time in
        proportion to the formula's past reach, not to its length. A later update's first
        sample comes after every signal's last one; its values there read back at most the
        past-time operators' reach, so each signal keeps its last sample before that reach
        (whose value holds from before it) and one more for rounding. With an unbounded past
        operator the whole history counts."""
        steps = formula.past_horizon
        if steps is None:
            return
        lasts = [s[-1][0] for s in self._history.values() if s]
        if not lasts:
            return
        cut = min(lasts) - steps * self._RESOLUTION * (1.0 + 1e-9) - 1e-9
        for samples in self._history.values():
            keep = bisect.bisect_left(samples, (cut,)) - 2
            if keep > 0:
                del samples[:keep]


def _time(t: Any) -> float:
    """A sample's time, kept an int when it is one (for printing as RTAMT does)."""
    if isinstance(t, int) and not isinstance(t, bool):
        return t
    return float(t)


def _seconds(unit: str) -> float:
    return {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}[unit]


def _pairs(pairs: Iterable[Any]) -> Iterable[tuple[str, float]]:
    for item in pairs:
        try:
            name, value = item
            yield str(name), float(value)
        except (TypeError, ValueError):
            raise RTAMTException(f"update: {item!r} is not a (name, value) pair") from None
