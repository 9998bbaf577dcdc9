"""The exact reference for more than three stations: least-squares minimizers.

``multilaterate`` answers, for the inputs as rounded to the data dtype and taken
as exact binary rationals, the minimizer of one of four objectives:

``"squared"``
    Σ(‖x − aᵢ‖² − rᵢ²)², squared-range least squares (Beck, Stoica & Li, IEEE TSP
    56(5), 2008): the **global** minimizer, exact up to the last step — the root μ
    of a degree-7 integer polynomial is bracketed by exact signs to 2^-230 of its
    scale (:mod:`roundoff.truth.squared`).
``"range"``
    Σ(‖x − aᵢ‖ − rᵢ)², range least squares (maximum likelihood under Gaussian
    range noise): a **locally** certified minimizer (:mod:`roundoff.truth.range_ls`);
    no closed form exists and no global certificate is given.
``"linear"``, ``"linear_centred"``
    The least-squares solution of the linearized system (one sphere subtracted,
    or the mean of them), exact rationals: the reference of the linear solvers.

Coplanar stations flag COPLANAR_STATIONS and give both mirror minimizers as
``upper``/``lower`` (upper on the side ν = (a₂ − a₁) × (aⱼ − a₁) points to);
collinear ones are DEGENERATE_STATIONS (a circle of minimizers). Given the range
noise σ, "range" runs the side test (:mod:`roundoff.truth.side`): AMBIGUOUS_SIDE and
both certified minima where the data cannot tell the two sides of the plane apart.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.core.dtypes import float_dtype
from roundoff.core.inputs import prepare_multi, prepare_sigma
from roundoff.core.status import MULTI_STATUS_DTYPE, NO_ANSWER, Status
from roundoff.truth import range_ls, squared, valley
from roundoff.truth import side as side_test
from roundoff.truth.dyadic import integer_case
from roundoff.truth.float32 import round_pair_to_float32
from roundoff.truth.solver import DEFAULT_PREC, _to_mpf_u, rational_pairs

#: The objectives the truth knows, and the solvers are measured against.
OBJECTIVES = ("squared", "range", "linear", "linear_centred")


@dataclass(frozen=True)
class LeastSquaresTruth:
    """Exact minimizers of a batch, held as rationals num / den · 2^exp.

    num_upper, num_lower: (N, 3) object arrays of ints; den (N,) (0: no answer);
    exp (N,); ``status`` (batch shape); equal branches unless COPLANAR_STATIONS.
    """

    num_upper: npt.NDArray[np.object_]
    num_lower: npt.NDArray[np.object_]
    den: npt.NDArray[np.object_]
    exp: npt.NDArray[np.object_]
    status: npt.NDArray[np.uint16]
    objective: str
    batch_shape: tuple[int, ...]
    dtype: np.dtype[np.floating[Any]]
    prec: int

    def _shape(self, a: npt.NDArray[Any]) -> npt.NDArray[Any]:
        return a.reshape(*self.batch_shape, 3)

    @cached_property
    def _pairs(self) -> tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], ...]:
        out = []
        for num in (self.num_upper, self.num_lower):
            hi, lo = rational_pairs(num, self.den, self.exp)
            out.append((self._shape(hi), self._shape(lo)))
        return tuple(out)

    def to_float64_pair(
        self,
    ) -> tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], ...]:
        """Both branches as float64 double-doubles (hi correctly rounded, lo the rest).

        Returns
        -------
        tuple
            ((hi, lo) of upper, (hi, lo) of lower), each (..., 3); NaN without answer.
        """
        return self._pairs

    def to_float64(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Both branches correctly rounded to float64.

        Returns
        -------
        tuple of ndarray
            (upper, lower), each (..., 3).
        """
        (uh, _), (lh, _) = self._pairs
        return uh, lh

    def rounded(self) -> tuple[npt.NDArray[np.floating[Any]], npt.NDArray[np.floating[Any]]]:
        """Both branches correctly rounded to the data dtype.

        Returns
        -------
        tuple of ndarray
            (upper, lower), each (..., 3) in the data dtype.
        """
        (uh, ul), (lh, ll) = self._pairs
        if self.dtype == np.float64:
            return uh, lh
        return round_pair_to_float32(uh, ul), round_pair_to_float32(lh, ll)

    @cached_property
    def upper(self) -> npt.NDArray[np.object_]:
        """(..., 3) object array of mpmath numbers holding ``prec`` bits."""
        return self._shape(
            _to_mpf_u(self.num_upper, self.den[:, None], self.exp[:, None], self.prec)
        )

    @cached_property
    def lower(self) -> npt.NDArray[np.object_]:
        """(..., 3) object array of mpmath numbers holding ``prec`` bits."""
        return self._shape(
            _to_mpf_u(self.num_lower, self.den[:, None], self.exp[:, None], self.prec)
        )


def multilaterate(
    stations: Any,
    ranges: Any,
    *,
    objective: str = "squared",
    dtype: Any = "float64",
    prec: int = DEFAULT_PREC,
    starts: Any = None,
    sigma: Any = None,
) -> LeastSquaresTruth:
    """The exact minimizer of a least-squares objective for n ≥ 3 stations.

    Parameters
    ----------
    stations : array-like, shape (..., n, 3)
        Station positions (any length unit).
    ranges : array-like, shape (..., n)
        Measured ranges, noisy or not (same unit).
    objective : str
        One of :data:`OBJECTIVES` (module docstring): "squared" is global and exact,
        "range" is certified locally only.
    dtype : float32 or float64
        Inputs are rounded to it first and then taken as exact.
    prec : int
        Bits kept of the irrational parts (square roots; the range Newton's steps).
    starts : array-like, shape (..., k, 3), optional
        More starting points for "range" (e.g. every solver's answers to these cases;
        NaN rows are skipped): each is refined and certified like the truth's own, and
        the certified minimum with the lowest objective wins.
    sigma : array-like, shape (..., n) or broadcastable, optional
        Range noise per station: the side test for "range" (module docstring).

    Returns
    -------
    LeastSquaresTruth
        Both branches and the exact statuses; ``to_float64_pair()`` for measuring.
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    dt = float_dtype(dtype, argument="dtype")
    batch = prepare_multi(stations, ranges, dt)
    N = batch.ranges.shape[0]
    status = batch.status.astype(MULTI_STATUS_DTYPE)
    n = batch.ranges.shape[1]
    sig = prepare_sigma(sigma, batch.batch_shape, n) if sigma is not None else None
    num_up = np.zeros((N, 3), dtype=object)
    num_lo = np.zeros((N, 3), dtype=object)
    den = np.zeros(N, dtype=object)
    exp = np.zeros(N, dtype=object)
    todo = np.flatnonzero(status == 0)
    cases = [integer_case(batch.stations[i], batch.ranges[i]) for i in todo]
    extra = None
    if starts is not None:
        extra = np.asarray(starts, dtype=np.float64).reshape(N, -1, 3)

    def solve(
        st: npt.NDArray[Any], rg: npt.NDArray[Any], cs: list[Any], rows: Any = todo
    ) -> list[Any]:
        if objective == "range":
            more = None if extra is None else extra[rows]
            return _range_answers(st, rg, cs, prec, more, None if sig is None else sig[rows])
        if objective == "squared":
            return [(squared.squared_case(A, R, prec), k) for A, R, k in cs]
        centred = objective == "linear_centred"
        return [(squared.linear_case(A, R, centred), k) for A, R, k in cs]

    try:
        answers = solve(batch.stations[todo], batch.ranges[todo], cases)
    except ARITHMETIC:
        # One case's float starting guess out of range must not fail the batch: case by
        # case, and a case that still fails has no certified answer.
        answers = [
            _guarded(
                lambda st, rg, cs, i=i: solve(st, rg, cs, [i]),
                batch.stations[[i]],
                batch.ranges[[i]],
                c,
            )
            for i, c in zip(todo, cases, strict=True)
        ]
    for i, ((flag, up, lo, d), k) in zip(todo, answers, strict=True):
        status[i] = flag
        if flag & int(NO_ANSWER) or d == 0:
            continue
        num_up[i], num_lo[i], den[i], exp[i] = up, lo, d, k
    return LeastSquaresTruth(
        num_up,
        num_lo,
        den,
        exp,
        status.reshape(batch.batch_shape),
        objective,
        batch.batch_shape,
        dt,
        prec,
    )


#: The errors of the floating-point parts of the truth (its starting guesses).
ARITHMETIC = (OverflowError, ZeroDivisionError, FloatingPointError)


def _guarded(solve: Any, st: npt.NDArray[Any], rg: npt.NDArray[Any], case: Any) -> Any:
    """One case's answer, or NOT_CONVERGED where its floating-point part overflows."""
    try:
        return solve(st, rg, [case])[0]
    except ARITHMETIC:
        return (int(Status.NOT_CONVERGED), [0, 0, 0], [0, 0, 0], 0), case[2]


def _starts(
    stations: npt.NDArray[Any],
    cases: list[tuple[Any, ...]],
    prec: int,
    extra: npt.NDArray[np.float64] | None,
) -> tuple[list[Any], list[int], list[squared.Answer]]:
    """The float starts of the range truth (each case's squared minimizers, their mirror
    and lifted images, and the finite rows of ``extra``), their cases, and each case's
    squared answer (whose flags the range answer keeps)."""
    starts: list[Any] = []
    owners: list[int] = []
    sq = []
    for j, (A, R, k) in enumerate(cases):
        ans = squared.squared_case(A, R, prec)
        sq.append(ans)
        if ans[0] & int(Status.DEGENERATE_STATIONS):
            continue  # collinear: a circle of minimizers, none to certify
        pts: list[Any] = []
        if ans[3] != 0:
            # Two starts where the squared truth has two minimizers (coplanar stations,
            # or Beck's hard case off a plane).
            two = 2 if ans[0] & int(Status.COPLANAR_STATIONS) or ans[1] != ans[2] else 1
            pts = list(
                rational_pairs(
                    np.array([ans[1], ans[2]][:two], dtype=object),
                    np.array([ans[3]] * two, dtype=object),
                    np.array([k] * two, dtype=object),
                )[0]
            )
        more = [q for p in pts for q in _float_mirror(stations[j], p)]
        given = [] if extra is None else [p for p in extra[j] if np.isfinite(p).all()]
        starts.extend(pts + more + given)
        owners.extend([j] * (len(pts) + len(more) + len(given)))
    return starts, owners, sq


def _range_answers(
    stations: npt.NDArray[Any],
    ranges: npt.NDArray[Any],
    cases: list[tuple[Any, ...]],
    prec: int,
    extra: npt.NDArray[np.float64] | None = None,
    sigma: npt.NDArray[np.float64] | None = None,
) -> list[tuple[squared.Answer, int]]:
    """Range least squares for a batch: float starts (the squared minimizers, their
    mirrors, and ``extra`` (M, k, 3) given by the caller), integer refinement, the best;
    with ``sigma`` (M, n), the side test."""
    frac = prec + 32
    starts, owners, sq = _starts(stations, cases, prec, extra)
    found = (
        range_ls.float_newton(stations[owners], ranges[owners], np.array(starts).reshape(-1, 3))
        if starts
        else np.zeros((0, 3))
    )
    best: list[tuple[list[int], int] | None] = [None] * len(cases)
    certified: list[list[tuple[list[int], int]]] = [[] for _ in cases]
    seen: dict[int, list[Any]] = {}
    failed: dict[int, list[Any]] = {}
    for p, j in zip(found, owners, strict=True):
        A, R, k = cases[j]
        if not np.isfinite(p).all():
            continue
        # Starts that reached the same float point need one refinement, not several.
        size = float(np.ptp(stations[j], axis=0).max()) + float(np.abs(p).max())
        if any(np.abs(p - q).max() <= 1e-9 * size for q in seen.get(j, [])):
            continue
        seen.setdefault(j, []).append(p)
        X = [range_ls.to_fixed(float(c), k, frac) for c in p]
        got = range_ls.refine(X, A, R, frac, prec)
        (failed.setdefault(j, []) if got is None else certified[j]).append(got or p)
        if got is not None and ((held := best[j]) is None or got[1] < held[1]):
            best[j] = got
    valley.certify(stations, ranges, cases, failed, best, prec, frac)
    fl = [bool(a[0] & int(Status.COPLANAR_STATIONS)) for a in sq]
    mirrors, planes = side_test.mirror_minima(
        stations, ranges, cases, best, certified, sigma, fl, prec, frac
    )
    out = []
    for j, (A, R, k) in enumerate(cases):
        flag = sq[j][0]
        found_j = best[j]
        if found_j is None:
            bad = flag if flag & int(NO_ANSWER) else int(Status.NOT_CONVERGED)
            out.append(((bad, [0, 0, 0], [0, 0, 0], 0), k))
            continue
        X = found_j[0]
        if flag & int(Status.COPLANAR_STATIONS):
            out.append(((int(Status.COPLANAR_STATIONS), *_mirror_pair(X, A, frac), 1 << frac), k))
        else:
            pair = _symmetric_pair(X, A, R, sq[j], frac, prec)
            flag = 0
            if sigma is not None and (sigma[j] > 0).all():
                pair = pair or side_test.side_pair(
                    stations[j], ranges[j], cases[j], found_j, certified[j], sigma[j], prec, frac,
                    mirrors.get(j, []), planes.get(j),
                )  # fmt: skip
                flag = int(Status.AMBIGUOUS_SIDE) if pair is not None else 0
            out.append(((flag, *(pair or (X, list(X))), 1 << frac), k))
    return out


def _mirror_pair(X: list[int], A: list[Any], frac: int) -> tuple[list[int], list[int]]:
    """Coplanar stations: X and its mirror image in their plane, (upper, lower)."""
    nu = squared.plane_normal(A)
    Y = range_ls.mirror(X, A, nu, frac)
    side = sum((X[i] - (A[0][i] << frac)) * nu[i] for i in range(3))
    return (X, Y) if side >= 0 else (Y, X)


def _symmetric_pair(
    X: list[int], A: list[Any], R: list[int], sq: squared.Answer, frac: int, prec: int
) -> tuple[list[int], list[int]] | None:
    """Both range minimizers where the data are exactly mirror-symmetric (Beck's hard
    case off a plane: the squared truth's two minimizers U, L give the plane, their
    perpendicular bisector): (upper, lower), upper on U's side, the mirror image of the
    certified X certified in turn; None where the data are not exactly symmetric."""
    status, U, L, den = sq
    if status != 0 or den == 0 or U == L:
        return None
    d = [U[i] - L[i] for i in range(3)]
    m2 = [U[i] + L[i] for i in range(3)]  # 2·den·(midpoint)
    dd = d[0] ** 2 + d[1] ** 2 + d[2] ** 2

    def reflected(P: list[int], scale: int) -> list[int]:
        # P·2^-scale reflected, times den·dd·2^scale: exact integers.
        t = sum((2 * den * P[i] - (m2[i] << scale)) * d[i] for i in range(3))
        return [P[i] * den * dd - t * d[i] for i in range(3)]

    stations = {(tuple(a[i] * den * dd for i in range(3)), r) for a, r in zip(A, R, strict=True)}
    if any((tuple(reflected(a, 0)), r) not in stations for a, r in zip(A, R, strict=True)):
        return None
    Y = [c // (den * dd) for c in reflected(X, frac)]
    certified = range_ls.refine(Y, A, R, frac, prec)
    if certified is None:
        return None
    Y = certified[0]
    side = sum((2 * den * X[i] - (m2[i] << frac)) * d[i] for i in range(3))
    return (X, Y) if side >= 0 else (Y, X)


def _float_mirror(stations: npt.NDArray[Any], p: npt.NDArray[np.float64]) -> list[Any]:
    """More starts: p reflected in the stations' least-squares plane, and, where the
    stations are nearly coplanar and p nearly on their plane, p lifted off it on both
    sides (on the plane of coplanar stations the out-of-plane gradient is zero, so
    Newton from there never finds minima off it)."""
    st = np.asarray(stations, dtype=np.float64)
    c = st.mean(axis=0)
    s, v = portable.singular_values((st - c)[None])
    s, normal = s[0], v[0, :, 2]
    size = float(portable.norm(st - c).max())
    along = float(portable.dot(p - c, normal))
    height = abs(along)
    out = [p - 2.0 * height * np.sign(along) * normal]
    if s[-1] <= 1e-3 * s[0] and height <= 0.05 * size:
        out += [p + 0.05 * size * normal, p - 0.05 * size * normal]
    return out


def nearest_local_minimum(
    stations: Any,
    ranges: Any,
    points: Any,
    *,
    dtype: Any = "float64",
    prec: int = DEFAULT_PREC,
) -> tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], npt.NDArray[np.bool_]]:
    """The certified local minimizer of range least squares that Newton reaches from
    given points (the one a local solver that ended there was converging to).

    Parameters
    ----------
    stations : array-like, shape (N, n, 3)
    ranges : array-like, shape (N, n)
    points : array-like, shape (N, 3)
        Where a solver stopped (float64).
    dtype : float32 or float64
        The data dtype the inputs are rounded to.
    prec : int
        Bits of the certificate.

    Returns
    -------
    (hi, lo) : tuple of ndarray, shape (N, 3)
        The minimizer as a float64 double-double (NaN where none was certified).
    found : ndarray of bool, shape (N,)
    """
    dt = float_dtype(dtype, argument="dtype")
    batch = prepare_multi(stations, ranges, dt)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    N = pts.shape[0]
    frac = prec + 32
    num = np.zeros((N, 3), dtype=object)
    den = np.zeros(N, dtype=object)
    exp = np.zeros(N, dtype=object)
    found = np.zeros(N, dtype=bool)
    for i in range(N):
        if batch.status[i] != 0 or not np.isfinite(pts[i]).all():
            continue
        A, R, k = integer_case(batch.stations[i], batch.ranges[i])
        got = range_ls.refine(
            [range_ls.to_fixed(float(c), k, frac) for c in pts[i]], A, R, frac, prec
        )
        if got is not None:
            num[i], den[i], exp[i], found[i] = got[0], 1 << frac, k, True
    return rational_pairs(num, den, exp), found
