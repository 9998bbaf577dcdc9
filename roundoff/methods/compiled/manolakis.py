"""``manolakis`` compiled: the scalar form of :func:`roundoff.methods.manolakis.constants`
and of its evaluation (per case), and of the tracking path of
:func:`roundoff.api.precompute` (one station triple, many range triples)."""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.core.contract import FloatArray, MethodOutput
from roundoff.kernels.jit import kernel, like, nonneg_max, writable
from roundoff.methods.compiled._shared import (
    DEGENERATE,
    NO_REAL,
    OVERFLOW,
    cross,
    dot,
    finite3,
    run,
    station,
    sub,
)


@kernel
def loop(stations: Any, ranges: Any, upper: Any, lower: Any, status: Any) -> None:
    """The kernel: every case of the batch into ``upper``, ``lower``, ``status``.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
    ranges : ndarray, shape (N, 3)
        In one float dtype (C order, writable).
    upper, lower : ndarray, shape (N, 3)
        Written: both branches.
    status : ndarray of uint8, shape (N,)
        Written: the flags the evaluation decides.

    It is long because form (13) is written out entry by entry (A, b, Q, g, c, n̂ and
    the quadratic form), as its numpy form is: one line per formula.
    """
    for i in range(stations.shape[0]):
        p1 = station(stations, i, 0)
        v1 = sub(station(stations, i, 1), p1)
        v2 = sub(station(stations, i, 2), p1)
        s12 = dot(v1, v1)
        s13 = dot(v2, v2)
        gg = dot(v1, v2)
        det = s12 * s13 - gg * gg
        a = s13 / det
        c = -gg / det
        d = s12 / det
        half, quarter = like(a, 0.5), like(a, 0.25)
        mhalf, mquarter = like(a, -0.5), like(a, -0.25)
        M0 = (a * v1[0] + c * v2[0], a * v1[1] + c * v2[1], a * v1[2] + c * v2[2])
        M1 = (c * v1[0] + d * v2[0], c * v1[1] + d * v2[1], c * v1[2] + d * v2[2])
        # A = M E (rows i: (M0 + M1)/2, -M0/2, -M1/2); b = p1 + M e0.
        b = (
            p1[0] + (s12 * M0[0] + s13 * M1[0]) * half,
            p1[1] + (s12 * M0[1] + s13 * M1[1]) * half,
            p1[2] + (s12 * M0[2] + s13 * M1[2]) * half,
        )
        A0 = ((M0[0] + M1[0]) * half, M0[0] * mhalf, M1[0] * mhalf)
        A1 = ((M0[1] + M1[1]) * half, M0[1] * mhalf, M1[1] * mhalf)
        A2 = ((M0[2] + M1[2]) * half, M0[2] * mhalf, M1[2] * mhalf)
        Q00 = (a + c * like(a, 2.0) + d) * mquarter
        Q01 = (a + c) * quarter
        Q02 = (c + d) * quarter
        Qr0 = (Q00, Q01, Q02)
        Qr1 = (Q01, a * mquarter, c * mquarter)
        Qr2 = (Q02, c * mquarter, d * mquarter)
        t0 = a * s12 + c * s13
        t1 = c * s12 + d * s13
        g = (like(a, 1.0) - (t0 + t1) * half, t0 * half, t1 * half)
        c0 = (s12 * t0 + s13 * t1) * mquarter
        n = cross(v1, v2)
        nlen = np.sqrt(dot(n, n))
        n_hat = (n[0] / nlen, n[1] / nlen, n[2] / nlen)

        degenerate = np.isfinite(det) and not (det > like(det, 0.0))
        finite = (
            np.isfinite(det)
            and finite3(b)
            and np.isfinite(c0)
            and finite3(n_hat)
            and finite3(A0)
            and finite3(A1)
            and finite3(A2)
            and finite3(Qr0)
            and finite3(Qr1)
            and finite3(Qr2)
            and finite3(g)
        )
        flags = 0
        if not finite and not degenerate:
            flags |= OVERFLOW
        if degenerate:
            flags |= DEGENERATE

        r1, r2, r3 = ranges[i, 0], ranges[i, 1], ranges[i, 2]
        s = (r1 * r1, r2 * r2, r3 * r3)
        ps = (
            A0[0] * s[0] + A0[1] * s[1] + A0[2] * s[2] + b[0],
            A1[0] * s[0] + A1[1] * s[1] + A1[2] * s[2] + b[1],
            A2[0] * s[0] + A2[1] * s[1] + A2[2] * s[2] + b[2],
        )
        Qs = (
            Qr0[0] * s[0] + Qr0[1] * s[1] + Qr0[2] * s[2],
            Qr1[0] * s[0] + Qr1[1] * s[1] + Qr1[2] * s[2],
            Qr2[0] * s[0] + Qr2[1] * s[1] + Qr2[2] * s[2],
        )
        h2 = (s[0] * Qs[0] + s[1] * Qs[1] + s[2] * Qs[2]) + (
            g[0] * s[0] + g[1] * s[1] + g[2] * s[2]
        )
        h2 = h2 + c0
        root = np.sqrt(nonneg_max(h2))
        status[i] = _finish(flags, ps, root, n_hat, h2, upper, lower, i)


@kernel
def _finish(
    flags: int, ps: Any, root: Any, n_hat: Any, h2: Any, upper: Any, lower: Any, i: int
) -> int:
    """Both branches p ± root n̂ into row i; the flags of
    :func:`roundoff.methods.manolakis.finish_solve`."""
    for k in range(3):
        lift = root * n_hat[k]
        upper[i, k] = ps[k] + lift
        lower[i, k] = ps[k] - lift
    if flags == 0:
        if h2 < like(h2, 0.0):
            flags |= NO_REAL
        if not (np.isfinite(h2) and finite3(ps)):
            flags |= OVERFLOW
    return flags


@kernel
def tracking_loop(
    A: Any,
    b: Any,
    Q: Any,
    g: Any,
    c: Any,
    n_hat: Any,
    station_status: int,
    ranges: Any,
    upper: Any,
    lower: Any,
    status: Any,
) -> None:
    """The tracking kernel: fixes of one station triple's constants into the outputs.

    Parameters
    ----------
    A, Q : ndarray, shape (3, 3)
    b, g, n_hat : ndarray, shape (3,)
    c : scalar
        Form (13)'s constants, in the compute dtype.
    station_status : int
        The stations' flags.
    ranges : ndarray, shape (N, 3)
    upper, lower : ndarray, shape (N, 3)
        Written: both branches.
    status : ndarray of uint8, shape (N,)
        Written: the flags.
    """
    for i in range(ranges.shape[0]):
        r1, r2, r3 = ranges[i, 0], ranges[i, 1], ranges[i, 2]
        s0, s1, s2 = r1 * r1, r2 * r2, r3 * r3
        Qs0 = Q[0, 0] * s0 + Q[0, 1] * s1 + Q[0, 2] * s2
        Qs1 = Q[1, 0] * s0 + Q[1, 1] * s1 + Q[1, 2] * s2
        Qs2 = Q[2, 0] * s0 + Q[2, 1] * s1 + Q[2, 2] * s2
        q = ((s0 * Qs0 + s1 * Qs1 + s2 * Qs2) + (g[0] * s0 + g[1] * s1 + g[2] * s2)) + c
        root = np.sqrt(nonneg_max(q))
        finite = np.isfinite(q)
        for k in range(3):
            p = A[k, 0] * s0 + A[k, 1] * s1 + A[k, 2] * s2 + b[k]
            lift = root * n_hat[k]
            upper[i, k] = p + lift
            lower[i, k] = p - lift
            finite = finite and np.isfinite(upper[i, k])
        flags = station_status
        if station_status == 0:
            if q < like(q, 0.0):
                flags |= NO_REAL
            if not finite:
                flags |= OVERFLOW
        status[i] = flags


def evaluate(stations: FloatArray, ranges: FloatArray) -> MethodOutput:
    """Both branches by Manolakis' matrix form (13), constants per case, compiled.

    Parameters
    ----------
    stations : ndarray, shape (N, 3, 3)
        p1, p2, p3 in the compute dtype.
    ranges : ndarray, shape (N, 3)
        r1, r2, r3 in the same dtype.

    Returns
    -------
    MethodOutput
        Bit for bit :func:`roundoff.methods.manolakis.evaluate`'s.
    """
    return run(loop, stations, ranges)


def solve_tracking(
    A: FloatArray,
    b: FloatArray,
    Q: FloatArray,
    g: FloatArray,
    c: Any,
    n_hat: FloatArray,
    station_status: int,
    ranges: FloatArray,
) -> MethodOutput:
    """Fixes of one station triple's constants for N range triples, compiled.

    Parameters
    ----------
    A, Q : ndarray, shape (3, 3)
    b, g, n_hat : ndarray, shape (3,)
    c : scalar
        The constants of form (13), in the compute dtype.
    station_status : int
        The stations' flags (a fix of failed stations keeps them alone).
    ranges : ndarray, shape (N, 3)
        In the compute dtype.

    Returns
    -------
    MethodOutput
        Bit for bit the numpy tracking path's.
    """
    rg = writable(ranges)
    n = rg.shape[0]
    upper = np.empty((n, 3), dtype=rg.dtype)
    lower = np.empty((n, 3), dtype=rg.dtype)
    status = np.zeros(n, dtype=np.uint8)
    with np.errstate(all="ignore"):
        tracking_loop(
            A, b, Q, g, rg.dtype.type(c), n_hat, int(station_status), rg, upper, lower, status
        )
    return MethodOutput(upper, lower, status)
