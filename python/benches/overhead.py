"""What the Python package costs beside the Rust run it wraps: a plain ensemble of 10^3
and of 10^6 members, each timed from the Python call to its numpy columns, against the
Rust side's own time (`Result.seconds`: the command's flags to its tables). The target is
within 5 % at 10^6 members. A benchmark, not a test: it prints what it measured.

    python python/benches/overhead.py [--backend cpu] [--repeat 3]
"""

import argparse
import time

import qcar

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--backend", default="cpu")
parser.add_argument("--repeat", type=int, default=3)
args = parser.parse_args()

print(f"{'members':>9} {'python s':>9} {'rust s':>9} {'overhead':>9}")
for members, periods in ((1_000, 200), (1_000_000, 2)):
    best = None
    for _ in range(args.repeat):
        start = time.perf_counter()
        r = qcar.ensemble(nf=members, periods=periods, record=1, backend=args.backend)
        total = time.perf_counter() - start
        if best is None or total < best[0]:
            best = (total, r.seconds)
    total, rust = best
    print(f"{members:>9} {total:>9.3f} {rust:>9.3f} {100 * (total - rust) / rust:>8.1f}%")
print(f"on {r.backend}")
