"""The commands about one geometry: solve one case (with its trace), rank the methods on
a user's stations and region."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from roundoff import cases, harness, metrics, report, truth
from roundoff.analysis import recommend
from roundoff.api import trilaterate
from roundoff.cli.sweeps import methods_to_measure
from roundoff.cli.values import UsageError, floats, read_points, region_box
from roundoff.core.inputs import prepare
from roundoff.core.status import describe
from roundoff.localize import trace as tr
from roundoff.methods import method_names
from roundoff.metrics import cost
from roundoff.multi import multi_method_names


def _points(args: argparse.Namespace, stations: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    if args.points:
        return read_points(args.points)
    # Default: the stations' bounding box grown by its size on every side.
    lo_hi = region_box(args.region, stations, (1.0, 1.0, 1.0))
    rng = np.random.default_rng(args.seed)
    return rng.uniform(lo_hi[:, 0], lo_hi[:, 1], size=(args.samples, 3))


#: ``recommend``'s bounds: stations (the multi-station families' own), and drawn points
#: (a few hundred MB at most, whatever the other options).
MAX_STATIONS = 64
MAX_SAMPLES = 1_000_000


def _check_recommend(args: argparse.Namespace, flat: np.ndarray[Any, Any]) -> None:
    """Every argument of ``recommend`` checked before any work, each in one line."""
    bad = np.flatnonzero(~np.isfinite(flat))
    if bad.size:
        k = int(bad[0])
        raise UsageError(
            f"--stations: station {k // 3 + 1}'s {'xyz'[k % 3]} is {flat[k]}; "
            "every coordinate must be a finite number"
        )
    if not (np.isfinite(args.sigma) and args.sigma >= 0):
        raise UsageError(f"--sigma: must be a finite number ≥ 0, got {args.sigma}")
    if args.samples > MAX_SAMPLES:
        raise UsageError(f"--samples: at most {MAX_SAMPLES}, got {args.samples}")


def cmd_recommend(args: argparse.Namespace) -> int:
    """Rank every method on the user's stations and region, and advise.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff recommend``.

    Returns
    -------
    int
        The exit status (0).
    """
    count = len([t for t in args.stations.replace(";", ",").split(",") if t.strip()])
    if count % 3 or count < 9:
        raise UsageError(
            f"--stations needs 3 numbers per station and at least 3 stations, got {count}"
        )
    if count > 3 * MAX_STATIONS:
        raise UsageError(f"--stations: at most {MAX_STATIONS} stations, got {count // 3}")
    flat = np.array(floats(args.stations, count, "--stations"))
    if args.motion:
        from roundoff.cli.tracking import cmd_recommend_tracking

        _check_recommend(args, flat)
        return cmd_recommend_tracking(args, flat)
    _check_recommend(args, flat)
    anchors = _anchor_sigma(args, count // 3)
    if count > 9:
        return _recommend_multi(args, flat, anchors)
    st = flat.reshape(3, 3)
    pts = _points(args, st)
    batch = cases.user_batch(st, pts, args.dtype, args.seed)
    n = pts.shape[0]
    precisions = [args.dtype] + (["mixed"] if args.dtype == "float32" else [])
    methods = methods_to_measure(args)
    table = harness.to_table(harness.measure_batch(batch, args.dtype, precisions, methods))
    ops = cost.operation_counts(methods)
    print(f"{n} points; stations {st.tolist()}")
    for a in recommend.advise(table, ops, {cases.USER_FAMILY: "your region"}):
        print(f"\n{a.precision}:")
        print(
            f"{'rank':<5}{'method':<28}{'p99 bits':>9}{'worst':>8}{'p99 rho':>10}"
            f"{'no answer':>11}{'ops/solve':>10}"
        )
        for i, sc in enumerate(a.scores, 1):
            print(
                f"{i:<5}{sc.method:<28}{sc.p99_bits:>9.1f}{sc.max_bits:>8.1f}"
                f"{report.fmt(sc.p99_rho):>10}{100 * sc.no_answer:>10.1f}%"
                f"{report.fmt(sc.ops):>10}"
            )
        print(f"advice: {a.sentence()}")
    return 0


def _anchor_sigma(args: argparse.Namespace, n: int) -> np.ndarray[Any, Any] | None:
    """``--anchor-sigma``: n positive finite numbers, for more than three stations
    (UsageError naming it otherwise); None where not given."""
    if args.anchor_sigma is None:
        return None
    if n <= 3 or args.motion:
        raise UsageError("--anchor-sigma: for more than three stations, without --motion")
    s = np.array(floats(args.anchor_sigma, n, "--anchor-sigma"))
    if not (np.isfinite(s).all() and (s > 0).all()):
        raise UsageError(f"--anchor-sigma: every sigma must be finite and > 0, got {s.tolist()}")
    return s


def _recommend_multi(
    args: argparse.Namespace, flat: np.ndarray[Any, Any], anchors: np.ndarray[Any, Any] | None
) -> int:
    """``recommend`` with n ≥ 4 stations: every least-squares solver on the user's
    stations and region, with range noise ``--sigma`` (or ``--anchor-sigma`` per station:
    then the solvers that weigh, by 1/σᵢ²), ranked by the report's rule."""
    from roundoff.analysis import multi as am
    from roundoff.cases.multistation import MultiCaseBatch
    from roundoff.harness.multi import measure_block

    st = flat.reshape(-1, 3)
    pts = _points(args, st)
    n, N = st.shape[0], pts.shape[0]
    rng = np.random.default_rng(args.seed)
    size = float(np.ptp(st, axis=0).max())
    stations = np.broadcast_to(st.astype(args.dtype).astype(np.float64), (N, n, 3)).copy()
    dist = np.linalg.norm(stations - pts[:, None, :], axis=2)
    base = args.sigma if anchors is None else float(anchors.min())
    each = base if anchors is None else anchors
    noisy = np.maximum(dist + each * rng.standard_normal(dist.shape), 0.0)
    batch = MultiCaseBatch(
        "your region",
        "noise",
        base / size if size else 0.0,
        n,
        stations,
        noisy.astype(args.dtype),
        pts,
        np.full(N, base),
        np.arange(N),
        None if anchors is None or (anchors == base).all() else anchors / base,
    )
    precisions = [args.dtype] + (["mixed"] if args.dtype == "float32" else [])
    methods = args.method or multi_method_names()
    table = measure_block(batch, "your region", methods, precisions)
    cols = am.as_columns(table)
    noise = f"sigma = {base:g}" if anchors is None else f"sigma per station {anchors.tolist()}"
    print(f"{N} points, {n} stations, range noise {noise}")
    acc = {(a["precision"], a["method"]): a for a in am.accuracy(cols)}
    eff = {(e["precision"], e["method"]): e for e in am.efficiency(cols, None)}
    for advice in am.advise(cols, noise_family=None):
        print(f"\n{advice.precision}:")
        print(
            f"{'rank':<5}{'solver':<20}{'objective':<16}{'p99 e_u':>10}{'lost':>8}{'RMSE/CRB':>10}"
        )
        for i, sc in enumerate(advice.scores, 1):
            a = acc[(advice.precision, sc.method)]
            e = eff.get((advice.precision, sc.method), {"ratio": float("nan")})
            print(
                f"{i:<5}{sc.method:<20}{a['objective']:<16}{report.fmt(a['p99_eu']):>10}"
                f"{100 * a['lost']:>7.1f}%{report.fmt(e['ratio']):>10}"
            )
        print(f"advice: {advice.sentence()}")
    return 0


def _print_trace(
    st: np.ndarray[Any, Any],
    rg: np.ndarray[Any, Any],
    name: str,
    dtype: str,
    compute: str,
    ref: truth.ExactSolution,
) -> None:
    flags = int(prepare(st, rg, dtype).status.reshape(-1)[0])
    if flags:
        # Such a row holds a placeholder case: its intermediates are not this input's.
        print(f"  trace: none — the input is flagged {describe(flags)}; no method ran on it")
        return
    traced = tr.trace(st, rg, method=name, dtype=dtype, compute_dtype=compute)
    exact = tr.exact_intermediates(ref)
    loc = tr.localize(st, rg, method=name, dtype=dtype, compute_dtype=compute, truth=ref)
    lost = loc.bits
    for key, value in traced.items():
        v = np.asarray(value).reshape(-1)
        x = np.asarray(exact.get(key, np.nan)).reshape(-1)
        shown = ", ".join(f"{a:.9g}" for a in v.tolist())
        want = ", ".join(f"{a:.9g}" for a in x.tolist())
        b = float(np.asarray(lost.get(key, np.nan)).reshape(-1)[0])
        fix = ""
        if key in loc.fixed:
            fix = f"  fixing it recovers {float(loc.recovered(key)):5.1f} bits"
        print(f"    {key:<7} {shown:<40} exact {want:<40} bits lost {b:5.1f}{fix}")
    for key in tr.GROUPS:
        if key in loc.fixed:
            label = "D3 D4 B1 B2" if key == "CM" else key
            gain = float(loc.recovered(key))
            print(f"    {label:<7} all exact: fixing them recovers {gain:.1f} bits")


def cmd_solve(args: argparse.Namespace) -> int:
    """One case: every method's solutions, status and error against the truth.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``roundoff solve``.

    Returns
    -------
    int
        The exit status (0).
    """
    st = np.array(floats(args.stations, 9, "--stations")).reshape(3, 3)
    rg = np.array(floats(args.ranges, 3, "--ranges"))
    dtype = args.dtype
    compute = args.compute_dtype or dtype
    st_r = st.astype(dtype)
    ref = truth.solve(st_r, rg, dtype=dtype)
    kappa = float(metrics.condition_number(st_r, rg.astype(dtype), ref))
    ru, rl = ref.to_float64()
    print(
        f"data {dtype}, compute {compute}; exact status {describe(int(ref.status))}, "
        f"κ = {report.fmt(kappa)}"
    )
    head = f"{'method':<10} {'upper':<44} {'lower':<44} {'status':<18} {'e_u':>9} {'bits':>6}"
    print(head)
    print("-" * len(head))

    def vec(v: np.ndarray[Any, Any]) -> str:
        return "(" + ", ".join(f"{x:.9g}" for x in v.tolist()) + ")"

    print(f"{'exact':<10} {vec(ru):<44} {vec(rl):<44} {describe(int(ref.status)):<18}")
    for name in args.method or method_names():
        sol = trilaterate(st, rg, method=name, dtype=dtype, compute_dtype=compute)
        e_u = float(metrics.error_in_units(sol, ref, st_r))
        print(
            f"{name:<10} {vec(sol.upper):<44} {vec(sol.lower):<44} "
            f"{describe(int(sol.status)):<18} {report.fmt(e_u):>9} "
            f"{report.fmt(float(metrics.bits_lost(e_u, metrics.precision_bits(dtype)))):>6}"
        )
        if args.trace:
            _print_trace(st, rg, name, dtype, compute, ref)
    return 0
