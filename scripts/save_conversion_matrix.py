#!/usr/bin/env python3
"""(Re)generate the shipped bank of B-spline -> Bézier matrices A(d, n) (paper Remark 1).

Writes one compressed ``A_d<d>.npz`` per degree into ``src/polytope_planner/path/conversion_data``
(or ``--out``), each holding the stacked per-interval ``(d + 1) x (d + 1)`` blocks of
``A(d, n)`` for ``n = d + 1 .. --max-n``. The default (degrees 2..5, n up to 66) gives the 250
matrices the package ships. Matrices outside the bank are computed on demand at run time and
go to the user cache, never to the package folder.

Usage::

    build/venv/bin/python scripts/save_conversion_matrix.py            # default bank
    build/venv/bin/python scripts/save_conversion_matrix.py --degrees 3 --max-n 120
    build/venv/bin/python scripts/save_conversion_matrix.py --check    # verify, write nothing
"""

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "src"))

from polytope_planner.path import bezier_matrix as conversion  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--degrees", type=int, nargs="+", default=list(conversion.BANK_DEGREES))
    ap.add_argument("--max-n", type=int, default=conversion.BANK_MAX_N)
    ap.add_argument("--out", default=os.path.dirname(conversion.bank_path(2)))
    ap.add_argument("--check", action="store_true", help="compare the existing files only")
    args = ap.parse_args(argv)
    total, size, bad = 0, 0, 0
    for d in args.degrees:
        ns = range(d + 1, args.max_n + 1)
        if args.check:
            conversion.clear_memory_cache()
            bank = conversion.load_bank(d, args.out)
            for n in ns:
                ref = conversion.compute_conversion_blocks(d, n)
                if n not in bank or not np.array_equal(bank[n], ref):
                    print("degree %d n %d: missing or different" % (d, n))
                    bad += 1
        else:
            conversion.save_bank(d, ns, args.out)
        path = conversion.bank_path(d, args.out)
        total += len(ns)
        size += os.path.getsize(path) if os.path.exists(path) else 0
        print("degree %d: n = %d..%d -> %s" % (d, d + 1, args.max_n, path))
    print("%d matrices, %.1f kB on disk" % (total, size / 1024.0))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
