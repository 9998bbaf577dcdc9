"""Argument values and input files of the command line: numbers (hex floats too),
counts, comma-separated vectors and CSV point files; mistakes are :class:`UsageError`."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import numpy as np

from roundoff.cases import MAX_INSTANCES


class UsageError(Exception):
    """A mistake in the command line itself: one line on stderr, exit status 2."""


def number(text: str) -> float:
    """A number as users and the report write them: decimal, negative, or a hex float.

    Parameters
    ----------
    text : str

    Returns
    -------
    float
        ValueError naming the text otherwise.
    """
    t = text.strip()
    try:
        return float.fromhex(t) if "0x" in t.lower() else float(t)
    except (ValueError, OverflowError) as exc:
        raise ValueError(f"{text!r} is not a number") from exc


def positive_int(text: str) -> int:
    """An argparse type: a whole number ≥ 1.

    Parameters
    ----------
    text : str

    Returns
    -------
    int
    """
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from exc
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def instances(text: str) -> int:
    """An argparse type: cases per sweep point, 1 to :data:`roundoff.cases.MAX_INSTANCES`.

    Parameters
    ----------
    text : str

    Returns
    -------
    int
    """
    value = positive_int(text)
    if value > MAX_INSTANCES:
        raise argparse.ArgumentTypeError(f"at most {MAX_INSTANCES} cases per sweep point")
    return value


def _float_arg(text: str, ok: Callable[[float], bool], want: str) -> float:
    """``text`` as a finite number for which ``ok`` holds (ArgumentTypeError otherwise)."""
    try:
        value = number(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc
    if not (np.isfinite(value) and ok(value)):
        raise argparse.ArgumentTypeError(f"must be {want}, got {text}")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0 (hex floats too).

    Parameters
    ----------
    text : str

    Returns
    -------
    float
    """
    return _float_arg(text, lambda v: v > 0, "a positive number")


def nonneg_float(text: str) -> float:
    """An argparse type: a finite number ≥ 0 (hex floats too).

    Parameters
    ----------
    text : str

    Returns
    -------
    float
    """
    return _float_arg(text, lambda v: v >= 0, "a number ≥ 0")


def floats(text: str, count: int, what: str) -> list[float]:
    """A comma-separated vector of a given length.

    Parameters
    ----------
    text : str
        Numbers separated by "," or ";".
    count : int
        How many there must be.
    what : str
        The option, for the message.

    Returns
    -------
    list of float
        :class:`UsageError` otherwise.
    """
    parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
    if len(parts) != count:
        raise UsageError(f"{what} needs {count} comma-separated numbers, got {len(parts)}")
    try:
        return [number(p) for p in parts]
    except ValueError as exc:
        raise UsageError(f"{what}: {exc}") from exc


def region_box(
    text: str | None, stations: np.ndarray[Any, Any], grow: tuple[float, float, float]
) -> np.ndarray[Any, Any]:
    """``--region`` as a (3, 2) box, or the stations' bounding box grown on each side of
    each axis by ``grow`` times its largest side; :class:`UsageError` for a reversed or
    non-finite region, or a box whose sides overflow.

    Parameters
    ----------
    text : str or None
        "xmin,xmax,ymin,ymax,zmin,zmax", or None for the default.
    stations : ndarray, shape (n, 3)
    grow : (float, float, float)
        The default's growth per axis, in units of the bounding box's largest side.

    Returns
    -------
    ndarray, shape (3, 2)
        Per axis (min, max).
    """
    if text:
        lo_hi = np.array(floats(text, 6, "--region")).reshape(3, 2)
        if not (np.isfinite(lo_hi).all() and (lo_hi[:, 1] >= lo_hi[:, 0]).all()):
            raise UsageError(
                "--region: each of x, y, z needs min ≤ max (xmin,xmax,ymin,ymax,zmin,zmax)"
            )
    else:
        lo, hi = stations.min(axis=0), stations.max(axis=0)
        with np.errstate(over="ignore", invalid="ignore"):  # refused just below
            pad = float((hi - lo).max()) * np.asarray(grow)
            lo_hi = np.stack([lo - pad, hi + pad], axis=1)
    with np.errstate(over="ignore", invalid="ignore"):
        finite = np.isfinite(lo_hi).all() and np.isfinite(lo_hi[:, 1] - lo_hi[:, 0]).all()
    if not finite:
        raise UsageError(
            ("--region" if text else "--stations (the default region)")
            + ": the box's sides overflow (max − min is not a finite number)"
        )
    return lo_hi


def read_points(path: str) -> np.ndarray[Any, Any]:
    """x,y,z rows of a CSV file; a first row that is not numbers is a header.

    Parameters
    ----------
    path : str

    Returns
    -------
    ndarray, shape (N, 3)
        :class:`UsageError` naming the file and line otherwise.
    """
    import csv

    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [r for r in csv.reader(f) if r and any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"--points: cannot read {path}: {exc}") from exc
    out = []
    for i, row in enumerate(rows):
        try:
            vals = [number(c) for c in row]
        except ValueError as exc:
            if i == 0:
                continue  # a header row
            raise UsageError(f"--points: {path} line {i + 1}: {exc}") from exc
        if len(vals) != 3:
            raise UsageError(f"--points: {path} line {i + 1}: needs x,y,z, got {len(vals)} values")
        out.append(vals)
    if not out:
        raise UsageError(f"--points: {path} has no x,y,z rows")
    return np.array(out)
