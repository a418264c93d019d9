"""How the default solve grows with the grid and the threads, and what it holds per node.

The paper's free-space problem (goal (0.5, 0.5, 0), point goal), the semi-Lagrangian scheme,
each configuration in a fresh process (``NUMBA_NUM_THREADS`` set before numba starts), the
kernels compiled outside the timing. Prints the machine and one table: passes, seconds, ns per
node and pass (sweeps only), the peak resident memory the solve added, per node.

    python benchmarks/bench_scaling.py                     # sides 101 161 241, headings 72 144, threads 1 2
    python benchmarks/bench_scaling.py --sides 101 161 --headings 72 --threads 2
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys

WORKER = r"""
import json, resource, sys
from planners import Car, Grid, solve
solve(Car(), Grid((21, 21, 8)), quiet=True)  # compile outside the timing
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
n, k = int(sys.argv[1]), int(sys.argv[2])
info = solve(Car(), Grid((n, n, k)), goal=(0.5, 0.5, 0.0), quiet=True).info
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
print(json.dumps({"passes": info.iterations, "seconds": info.seconds, "threads": info.threads,
                  "sweep_seconds": info.seconds - info.mask_seconds - info.seed_seconds,
                  "node_updates": info.node_updates, "added_bytes": 1024 * (after - before), "nodes": n * n * k}))
"""


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sides", type=int, nargs="+", default=[101, 161, 241], help="nodes per side in x and y")
    p.add_argument("--headings", type=int, nargs="+", default=[72, 144], help="nodes in theta")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="numba threads")
    args = p.parse_args(argv)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    print(f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''} cores={os.cpu_count()} "
          f"python={platform.python_version()}")
    print("| grid | nodes | threads | passes | seconds | ns / node / pass | added memory / node |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for n in args.sides:
        for k in args.headings:
            for threads in args.threads:
                env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
                out = subprocess.run([sys.executable, "-c", WORKER, str(n), str(k)], cwd=root, env=env,
                                     capture_output=True, text=True, check=True)
                r = json.loads(out.stdout.strip().splitlines()[-1])
                ns = 1e9 * r["sweep_seconds"] / max(r["node_updates"], 1)
                print(f"| {n}x{n}x{k} | {r['nodes']:,} | {r['threads']} | {r['passes']} | {r['seconds']:.2f} | {ns:.0f} | "
                      f"{r['added_bytes'] / r['nodes']:.0f} B |", flush=True)


if __name__ == "__main__":
    main()
