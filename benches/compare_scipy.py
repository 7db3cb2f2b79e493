#!/usr/bin/env python3
"""Time scipy and auvswarm on the same matrices in the same run and print the ratios.

Needs python3 with numpy and scipy, and the release binary (`cargo build --release`).
Each problem is generated once from a fixed seed, written as a JSON request (floats in
round-trip precision, so both solvers see identical numbers), solved by
`auvswarm prim|hungarian FILE` (its `solve_ms`: the algorithm alone, parsing and
validation excluded) and by scipy (wall time of the call on a float64 array). Both sides
report their best of `--repeat` runs, and the totals are cross-checked.

    python3 benches/compare_scipy.py [--bin target/release/auvswarm] [--repeat 5] [--quick]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

try:
    import numpy as np
    from scipy.optimize import linear_sum_assignment
    from scipy.sparse.csgraph import minimum_spanning_tree
    from scipy.spatial.distance import pdist, squareform
except ImportError as err:  # the script is optional: say what is missing and stop
    sys.exit(f"compare_scipy: needs numpy and scipy ({err})")


def best_of(repeat, fn):
    """Smallest wall time of `repeat` calls, in ms, and the last result."""
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        times.append((time.perf_counter() - start) * 1e3)
    return min(times), result


def ours(binary, sub, request, repeat, workdir):
    """Best `solve_ms` of `repeat` CLI runs on `request`, and the last response."""
    path = os.path.join(workdir, f"{sub}.json")
    with open(path, "w") as f:
        json.dump(request, f)
    best, response = float("inf"), None
    for _ in range(repeat):
        out = subprocess.run([binary, sub, path], capture_output=True, text=True, check=True)
        response = json.loads(out.stdout)
        best = min(best, response["solve_ms"])
    return best, response


def row(label, ours_ms, scipy_ms, agree):
    ratio = scipy_ms / ours_ms if ours_ms > 0 else float("inf")
    check = "yes" if agree else "NO"
    print(f"| {label:<28} | {ours_ms:>10.3f} | {scipy_ms:>10.3f} | {ratio:>7.1f}x | {check:^6} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bin", default=os.path.join("target", "release", "auvswarm"))
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="skip the 2000x2000 case")
    args = parser.parse_args()
    if not os.path.exists(args.bin):
        sys.exit(f"compare_scipy: {args.bin} not found; run `cargo build --release` first")

    rng = np.random.default_rng(2025)
    print(f"| {'problem':<28} | {'ours ms':>10} | {'scipy ms':>10} | {'ratio':>8} | {'agree':^6} |")
    print(f"|{'-' * 30}|{'-' * 11}:|{'-' * 11}:|{'-' * 9}:|:{'-' * 6}:|")
    with tempfile.TemporaryDirectory() as workdir:
        shapes = [(10, 10), (100, 100), (500, 500), (1000, 1000), (2000, 2000), (1000, 2000)]
        for rows, cols in shapes:
            if args.quick and rows == 2000:
                continue
            cost = rng.random((rows, cols))
            ours_ms, resp = ours(args.bin, "hungarian", {"cost": cost.tolist()}, args.repeat, workdir)
            scipy_ms, (r, c) = best_of(args.repeat, lambda: linear_sum_assignment(cost))
            reference = cost[r, c].sum()
            agree = abs(resp["total"] - reference) <= 1e-9 * max(1.0, abs(reference))
            row(f"hungarian {rows}x{cols}", ours_ms, scipy_ms, agree)
        for n in (100, 1000, 3000):
            points = rng.random((n, 3))
            ours_ms, resp = ours(args.bin, "prim", {"positions": points.tolist()}, args.repeat, workdir)
            # scipy has no MST from points: it builds the dense distance matrix first.
            scipy_ms, tree = best_of(
                args.repeat, lambda: minimum_spanning_tree(squareform(pdist(points)))
            )
            reference = tree.sum()
            agree = abs(resp["total"] - reference) <= 1e-9 * max(1.0, reference)
            row(f"prim positions n={n}", ours_ms, scipy_ms, agree)
        points = rng.random((1000, 3))
        dist = squareform(pdist(points))
        ours_ms, resp = ours(args.bin, "prim", {"cost": dist.tolist()}, args.repeat, workdir)
        scipy_ms, tree = best_of(args.repeat, lambda: minimum_spanning_tree(dist))
        reference = tree.sum()
        agree = abs(resp["total"] - reference) <= 1e-9 * max(1.0, reference)
        row("prim matrix n=1000", ours_ms, scipy_ms, agree)


if __name__ == "__main__":
    main()
