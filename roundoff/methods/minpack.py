"""MINPACK's Levenberg–Marquardt as ``scipy.optimize.least_squares(method="lm")`` runs it,
without its per-call wrapping: the baselines' iteration, bit for bit, in about half the
time (lsq on the generic family: 675 → 354 µs a case).

``least_squares(method="lm")`` hands MINPACK's ``lmder`` the user's residual and
Jacobian wrapped in scipy's ``VectorFunction`` (a copy and an equality test of x, a
cache, on every one of the ~70 evaluations of a solve), and evaluates both once more
before and after. That wrapping was about half of the ``lsq`` baselines' time in the
report. ``scipy.optimize.leastsq`` calls the same ``lmder`` with the callbacks as they
are; given least_squares's own arguments (its tolerances, ``maxfev = 100 n``,
``factor = 100``, ``diag = None`` — x_scale ``"jac"``, the default since scipy 1.16 —
and the Jacobian by rows) MINPACK sees the same numbers and takes the same steps
(tests/test_baselines.py compares the bits on every family).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

#: MINPACK's ``info`` codes that least_squares calls success (its statuses 1–4).
SUCCESS = (1, 2, 3, 4)


def lm(
    fun: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]],
    jac: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]],
    x0: Any,
    ftol: float = 1e-8,
    xtol: float = 1e-8,
    gtol: float = 1e-8,
) -> tuple[npt.NDArray[np.float64], bool]:
    """``least_squares(fun, x0, jac=jac, method="lm", ftol=, xtol=, gtol=)``'s ``x`` and
    ``success``.

    Parameters
    ----------
    fun : callable
        x (n,) → residuals (m,), m ≥ n, float64.
    jac : callable
        x (n,) → Jacobian (m, n), float64.
    x0 : array-like, shape (n,)
        The start (finite).
    ftol, xtol, gtol : float
        least_squares's tolerances (its defaults).

    Returns
    -------
    x : ndarray, shape (n,)
    success : bool
        MINPACK stopped on a tolerance, not on the evaluation limit.

    Raises
    ------
    ValueError
        Where least_squares raises it: residuals not finite at the start.
    """
    from scipy.optimize import leastsq

    x0 = np.atleast_1d(np.asarray(x0, dtype=np.float64))
    if not np.all(np.isfinite(np.atleast_1d(fun(x0)))):
        raise ValueError("Residuals are not finite in the initial point.")
    with warnings.catch_warnings():
        # leastsq warns where least_squares reports success=False (the limit reached).
        warnings.simplefilter("ignore", RuntimeWarning)
        x, info = leastsq(
            fun, x0, Dfun=jac, full_output=False, col_deriv=False, ftol=ftol, xtol=xtol,
            gtol=gtol, maxfev=100 * x0.size, factor=100.0, diag=None,
        )  # fmt: skip
    return np.asarray(x, dtype=np.float64), int(info) in SUCCESS
