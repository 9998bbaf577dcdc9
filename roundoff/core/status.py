"""Per-case status flags shared by every evaluation and by the ground truth."""

from __future__ import annotations

import enum

import numpy as np
import numpy.typing as npt


class Status(enum.IntFlag):
    """Flags describing one case's answer; ``OK`` (0) means none is raised.

    NO_REAL_SOLUTION
        The ranges are inconsistent (D4 < 0): both branches hold the foot point.
    DEGENERATE_STATIONS
        The stations are collinear or coincident (D3 = 0, or not positive as
        computed): both branches are NaN.
    INVALID_INPUT
        NaN, inf or a negative range among the case's inputs: both branches NaN.
    OVERFLOW
        A finite input is not representable in the data dtype, or an
        intermediate or the result overflowed: both branches NaN.
    NOT_CONVERGED
        An iterative solver (the ``lsq`` baseline) stopped without solving the
        equations: no convergence, or a least-squares point that is no
        intersection (typically stuck in the base plane). Its answer is kept.
    ON_BASE_PLANE
        Error propagation only (:mod:`roundoff.propagation`): the point lies on
        the base plane, where first-order propagation diverges (values inf).
    UNDERFLOW
        The case's lengths are so small that the evaluation's highest-degree
        intermediates (L^k, k the method's degree) fall below the dtype's
        normal range, where underflow would corrupt the answer silently:
        both branches NaN.
    COPLANAR_STATIONS
        More than three stations (:func:`roundoff.multilaterate`) that lie in
        one plane: the least-squares minimizer off that plane has a mirror
        image, and ``upper``/``lower`` are the two (equal where the minimizer
        lies on the plane). Three stations are always coplanar: ``multilaterate``
        flags them so; ``trilaterate`` (whose two branches are this pair by
        definition) does not.
    AMBIGUOUS_SIDE
        More than three stations nearly in one plane, given the range noise σ
        (:func:`roundoff.multilaterate`'s ``sigma``): the minima on the two sides
        of the stations' plane explain the ranges within what σ can distinguish
        (:mod:`roundoff.multi.side`); ``upper``/``lower`` are the two. Held only by
        multi-station statuses (:data:`MULTI_STATUS_DTYPE`).
    """

    OK = 0
    NO_REAL_SOLUTION = 1
    DEGENERATE_STATIONS = 2
    INVALID_INPUT = 4
    OVERFLOW = 8
    UNDERFLOW = 16
    NOT_CONVERGED = 32
    ON_BASE_PLANE = 64
    COPLANAR_STATIONS = 128
    AMBIGUOUS_SIDE = 256


#: The integer dtype status arrays are stored in.
STATUS_DTYPE = np.dtype(np.uint8)
#: The dtype of multi-station statuses (:func:`roundoff.multilaterate`, its truth): one
#: bit wider, for AMBIGUOUS_SIDE, which three stations never raise.
MULTI_STATUS_DTYPE = np.dtype(np.uint16)

#: Statuses whose branches are NaN by convention (no answer at all).
NO_ANSWER = Status.DEGENERATE_STATIONS | Status.INVALID_INPUT | Status.OVERFLOW | Status.UNDERFLOW


def describe(status: int) -> str:
    """A status value's readable name.

    Parameters
    ----------
    status : int
        Flags of :class:`Status` (0 is OK).

    Returns
    -------
    str
        E.g. ``"OK"`` or ``"NO_REAL_SOLUTION|OVERFLOW"``.
    """
    flag = Status(int(status))
    if flag == Status.OK:
        return "OK"
    return "|".join(m.name for m in Status if m.value and (flag & m) and m.name is not None)


def new_status(shape: tuple[int, ...]) -> npt.NDArray[np.uint8]:
    """An all-OK status array.

    Parameters
    ----------
    shape : tuple of int
        The batch shape.

    Returns
    -------
    ndarray of uint8
        Zeros of that shape.
    """
    return np.zeros(shape, dtype=STATUS_DTYPE)
