"""How often the lower bound confirms the range truth: ``python -m benchmarks.truth_bound``.

For every multi-station family at its fewest and most stations and its first and last
sweep value, the first ``--cases`` cases (data in ``--dtype``): the share the range truth
answers, the share of those whose minimum the interval branch and bound
(:mod:`roundoff.truth.bound`) confirms as global to within its gap, the most boxes alive
and the seconds of both. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from roundoff.cases.multistation import load_multi_families
from roundoff.truth import multistation as truth
from roundoff.truth.bound import range_lower_bound


def main() -> None:
    """Print the table (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=6)
    p.add_argument("--dtype", default="float64", choices=["float32", "float64"])
    args = p.parse_args()
    print("| family | n | value | truth answers | confirmed | most boxes | truth s | bound s |")
    print("|---|---|---|---|---|---|---|---|")
    totals = [0, 0]
    for name, fam in load_multi_families().items():
        for n in sorted({min(fam.stations), max(fam.stations)}):
            for index in sorted({0, len(fam.values) - 1}):
                b = fam.generate(args.dtype, n, index, count=args.cases)
                t0 = time.perf_counter()
                exact = truth.multilaterate(
                    b.stations, b.ranges, objective="range", dtype=args.dtype
                )
                t1 = time.perf_counter()
                up, _ = exact.to_float64()
                answered = np.isfinite(up).all(axis=1)
                results = [
                    range_lower_bound(b.stations[i], b.ranges[i].astype(np.float64), up[i])
                    for i in np.flatnonzero(answered)
                ]
                t2 = time.perf_counter()
                confirmed = sum(r.confirmed for r in results)
                totals[0] += confirmed
                totals[1] += len(results)
                boxes = max((r.boxes for r in results), default=0)
                print(
                    f"| {name} | {n} | {fam.values[index]:g} | {int(answered.sum())}/"
                    f"{args.cases} | {confirmed}/{len(results)} | {boxes} | {t1 - t0:.1f} "
                    f"| {t2 - t1:.1f} |",
                    flush=True,
                )
    print(f"\nconfirmed {totals[0]} of {totals[1]} cases the truth answers")


if __name__ == "__main__":
    main()
