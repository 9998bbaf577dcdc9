"""The generator registry: each family file names a generator registered here.

A generator is ``func(rng, value, count, **params)`` returning float64 stations
(count, 3, 3) and true points (count, 3) — or also (count, 3) range nudges in
ulps for an exact construction (see :func:`roundoff.truth.nudge`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from roundoff.cases.geometry import FloatArray

#: A generator returns (stations, points) — or (stations, points, nudges) for an exact
#: construction whose ranges are then moved by ``nudges`` (N, 3) ulps of the data dtype.
Generator = Callable[..., tuple[FloatArray, ...]]


@dataclass(frozen=True)
class GeneratorSpec:
    """A registered generator and the parameters it accepts (with defaults)."""

    name: str
    func: Generator
    defaults: dict[str, float]
    doc: str


_GENERATORS: dict[str, GeneratorSpec] = {}


def generator(name: str, **defaults: float) -> Callable[[Generator], Generator]:
    """Decorator registering a generator under a name.

    The generator is ``func(rng, value, count, **params)`` returning stations
    (count, 3, 3) and points (count, 3), float64 (and optionally (count, 3) range
    nudges in ulps); ``value`` is the family's sweep value for this batch.

    Parameters
    ----------
    name : str
        What family files call it.
    **defaults : float
        Every parameter it takes, with its default.

    Returns
    -------
    callable
        The decorator.
    """

    def decorate(func: Generator) -> Generator:
        _GENERATORS[name] = GeneratorSpec(name, func, dict(defaults), (func.__doc__ or "").strip())
        return func

    return decorate


def generator_names() -> list[str]:
    """Names of the registered generators, in registration order.

    Returns
    -------
    list of str
    """
    return list(_GENERATORS)


def get_generator(name: str) -> GeneratorSpec:
    """The registered generator of a name.

    Parameters
    ----------
    name : str

    Returns
    -------
    GeneratorSpec
        KeyError when there is none.
    """
    return _GENERATORS[name]


def known_generators() -> dict[str, GeneratorSpec]:
    """Every registered generator by name.

    Returns
    -------
    dict of str to GeneratorSpec
        A copy: registering goes through :func:`generator`.
    """
    return dict(_GENERATORS)
