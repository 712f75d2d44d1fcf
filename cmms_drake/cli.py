"""``cmms-plan``: the paper's examples from the command line.

With no arguments it plans the paper's three cases with every method and both
integrators, prints the table of :mod:`cmms_drake.paper`, and writes the table
(CSV), the paper's figures (PNG) and a Meshcat recording of each case's
simulation (HTML) to the output folder.
"""

import argparse
import csv
import os
import sys
import time

from cmms_drake.errors import CmmsError
from cmms_drake.paper import TableRow, format_table, paper_plans, table_rows
from cmms_drake.planning import plan
from cmms_drake.scenario import paper_scenario

CASES = ("5.1", "5.2", "5.3")
#: The method the paper shows for each case (its figures and our recording).
PAPER_METHOD = {"5.1": "old", "5.2": "lpp", "5.3": "old"}


def parser():
    p = argparse.ArgumentParser(
        prog="cmms-plan",
        description="Time-optimal trajectories for two arms carrying a bar (Moon and Ahmad, Sec. 5): "
                    "prints the paper's table beside ours and writes plots and Meshcat recordings.")
    p.add_argument("--case", choices=CASES, action="append",
                   help="paper case to run (repeat for several; default: all three)")
    p.add_argument("--method", choices=("lpp", "old", "fixed"),
                   help="plan only this method (default: LPP, OLD and the equal split)")
    p.add_argument("--alpha", type=float, default=0.5, help="load share of arm 1 for --method fixed (default 0.5)")
    p.add_argument("--integrator", choices=("reachability", "switching"), action="append",
                   help="integrator (repeat for both; default: both)")
    p.add_argument("--gridpoints", type=int, default=100, help="uniform gridpoints in s (default 100, at least 3)")
    p.add_argument("--output", default="cmms_output", help="output folder (default ./cmms_output)")
    p.add_argument("--no-plots", action="store_true", help="write no PNG figures")
    p.add_argument("--no-simulation", action="store_true", help="simulate nothing, write no recordings")
    p.add_argument("--meshcat", action="store_true",
                   help="serve the Meshcat visualizer live (prints its URL; waits for Ctrl-C at the end)")
    return p


def _check(args):
    if args.gridpoints < 3:
        raise CmmsError(f"--gridpoints must be at least 3, got {args.gridpoints}")
    if not 0.0 <= args.alpha <= 1.0:
        raise CmmsError(f"--alpha must lie in [0, 1], got {args.alpha}")


def _plan(case, method, args, plans):
    """The reachability plan of ``method`` for ``case``: from the table's plans if it made one."""
    label = method if method != "fixed" else f"fixed a={args.alpha:g}"
    if (label, "reachability") in plans:
        return plans[label, "reachability"]
    return plan(paper_scenario(case), method, num_gridpoints=args.gridpoints,
                **({"alpha": args.alpha} if method == "fixed" else {}))


def _figures(case, args, output, plans):
    """The paper's figures of ``case`` as PNG files in ``output``; returns their paths."""
    from cmms_drake import plots
    lpp, old = _plan(case, "lpp", args, plans), _plan(case, "old", args, plans)
    shown = lpp if PAPER_METHOD[case] == "lpp" else old
    figures = {"phase_plane": plots.phase_plane([lpp, old]),
               "load_distribution": plots.load_distribution(old),
               "joint_torques": plots.joint_torques(shown),
               "end_effector_forces": plots.end_effector_forces(shown),
               "alpha_curves": plots.alpha_curves(old.problem, 0.4, 0.5 * float(old.sdot.max()))}
    paths = []
    for name, figure in figures.items():
        paths.append(os.path.join(output, f"case_{case}_{name}.png"))
        figure.savefig(paths[-1], dpi=110)
    return paths


def _recording(case, args, output, meshcat, plans):
    from cmms_drake.simulation import simulate
    method = args.method or PAPER_METHOD[case]
    path = os.path.join(output, f"case_{case}_{method}_simulation.html")
    simulated = simulate(_plan(case, method, args, plans), html_path=path, meshcat=meshcat)
    return path, simulated


def run(args):
    _check(args)
    cases = tuple(args.case or CASES)
    integrators = tuple(args.integrator or ("reachability", "switching"))
    methods = None if args.method is None else [(args.method, args.alpha if args.method == "fixed" else None)]
    os.makedirs(args.output, exist_ok=True)
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat
        meshcat = StartMeshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    rows = []
    for case in cases:
        started = time.perf_counter()
        plans = paper_plans(case, args.gridpoints, integrators, methods)
        rows += table_rows(case, plans)
        written = [] if args.no_plots else _figures(case, args, args.output, plans)
        note = ""
        if not args.no_simulation:
            path, simulated = _recording(case, args, args.output, meshcat, plans)
            written.append(path)
            note = f", simulated (max tracking error {1e3 * simulated.max_tracking_error:.2f} mm)"
        print(f"case {case}: planned{note} in {time.perf_counter() - started:.1f} s; "
              f"wrote {len(written)} files", flush=True)
    print(format_table(rows))
    path = os.path.join(args.output, "table.csv")
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(TableRow._fields)
        writer.writerows(rows)
    others = [name for name, skipped in (("the figures", args.no_plots), ("the recordings", args.no_simulation))
              if not skipped]
    print(f"wrote {path}" + (f" and {' and '.join(others)} in {args.output}/" if others else ""))
    return meshcat


def main(argv=None):
    args = parser().parse_args(argv)
    try:
        meshcat = run(args)
    except (CmmsError, OSError) as error:
        print(f"cmms-plan: error: {error}", file=sys.stderr)
        return 2
    if meshcat is not None:
        print("serving Meshcat; press Ctrl-C to stop", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
