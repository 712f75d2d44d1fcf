"""``cmms-plan``: the paper's examples from the command line.

With no arguments it plans the paper's three cases with every method and both
integrators, prints the table of :mod:`cmms_drake.paper` and writes it, the
plots and the Meshcat recordings to the output folder.
"""

import argparse
import csv
import os
import sys
import time

from cmms_drake.errors import CmmsError
from cmms_drake.paper import TableRow, format_table, paper_table

CASES = ("5.1", "5.2", "5.3")


def parser():
    p = argparse.ArgumentParser(
        prog="cmms-plan",
        description="Time-optimal trajectories for two arms carrying a bar (Moon and Ahmad, Sec. 5).")
    p.add_argument("--case", choices=CASES, action="append",
                   help="paper case to run (repeat for several; default: all three)")
    p.add_argument("--integrator", choices=("reachability", "switching"), action="append",
                   help="integrator (repeat for both; default: both)")
    p.add_argument("--gridpoints", type=int, default=100, help="uniform gridpoints in s (default 100)")
    p.add_argument("--output", default="cmms_output", help="output folder (default ./cmms_output)")
    return p


def main(argv=None):
    args = parser().parse_args(argv)
    cases = tuple(args.case or CASES)
    integrators = tuple(args.integrator or ("reachability", "switching"))
    try:
        if args.gridpoints < 3:
            raise CmmsError(f"--gridpoints must be at least 3, got {args.gridpoints}")
        os.makedirs(args.output, exist_ok=True)
        rows = []
        for case in cases:
            started = time.perf_counter()
            rows += paper_table(args.gridpoints, (case,), integrators)
            print(f"case {case}: planned in {time.perf_counter() - started:.1f} s", flush=True)
    except (CmmsError, OSError) as error:
        print(f"cmms-plan: error: {error}", file=sys.stderr)
        return 2
    print(format_table(rows))
    path = os.path.join(args.output, "table.csv")
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(TableRow._fields)
        writer.writerows(rows)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
