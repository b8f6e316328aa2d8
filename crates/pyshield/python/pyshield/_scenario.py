"""Loading a scenario for an environment: a preset name, a file or a :class:`Scenario`, with
shield parameters replaced."""

from __future__ import annotations

from collections.abc import Mapping

from ._errors import ParameterError
from ._pyshield import Scenario


def load(scenario: str | Scenario, shield_params: Mapping[str, float] | None = None) -> Scenario:
    """A scenario from a preset name or a file path (a :class:`Scenario` is taken as is), with
    the ``[shield]`` parameters in ``shield_params`` replaced."""
    sc = scenario if isinstance(scenario, Scenario) else Scenario.load(str(scenario))
    if not shield_params:
        return sc
    known = sc.shield_params
    unknown = sorted(set(shield_params) - set(known))
    if unknown:
        raise ParameterError(
            f"shield_params: unknown key {unknown[0]!r}, expected one of {', '.join(known)}"
        )
    values = {}
    for k, v in shield_params.items():
        try:
            values[k] = float(v)
        except (TypeError, ValueError):
            raise ParameterError(f"shield_params[{k!r}]: expected a number, got {v!r}") from None
    return sc.with_shield(**values)
