"""Planning time of cmms_drake against Drake's Toppra, measured in one process.

    python benchmarks/planning_benchmark.py [--repeats 5] [--sizes 50 100 200 400]

Prints the median wall time of each planner (the plant and the joint path are
built once beforehand, for ours and for Drake's alike) and its ratio to Drake's
Toppra on the alpha = 0 problem (the bar welded to arm 2) at the same
gridpoints. Machines are shared and noisy: read the ratios, not the times.
"""

import argparse
import statistics
import time

import numpy as np

from cmms_drake import CmmsProblem, paper_scenario, ur5_pair
from cmms_drake.drake_toppra import DrakeToppraBaseline
from cmms_drake.planning import plan

#: With plan()'s torque check between gridpoints (the default) and, to show its cost, without
#: (Drake's Toppra has none).
PLANNERS = [
    ("lpp", "reachability", {}), ("lpp", "reachability", {"torque_tolerance": None}),
    ("lpp", "switching", {}),
    ("old", "reachability", {}), ("old", "reachability", {"torque_tolerance": None}),
    ("old", "switching", {}),
    ("fixed", "reachability", {"alpha": 0.0}),
]


def median_time(run, repeats):
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def point_times(problem, repeats, count=200):
    """The paper's own comparison: the cost of the bounds at one phase-plane point."""
    coefficients = problem.dynamics.evaluate(0.5)
    print(f"bounds at one phase-plane point (median of {repeats} x {count} calls):")
    reference = None
    for method, options in (("lpp", {}), ("old", {}), ("fixed", {"alpha": 0.5})):
        def run():
            for _ in range(count):
                problem.acceleration_bounds(0.5, 3.0, method, coefficients=coefficients, **options)
        elapsed = median_time(run, repeats) / count
        reference = reference or elapsed
        print(f"  {method:<6} {1e6 * elapsed:8.1f} us   {elapsed / reference:5.2f} x LPP")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200, 400])
    parser.add_argument("--case", default="5.1")
    args = parser.parse_args()
    problem = CmmsProblem(paper_scenario(args.case))
    drake = DrakeToppraBaseline(problem.scenario, 0, problem)
    point_times(problem, args.repeats)
    print(f"case {args.case}, median of {args.repeats} runs; ratio = time / Drake Toppra (alpha = 0)")
    print(f"{'N':>5} {'planner':<32} {'median ms':>10} {'ratio':>7} {'ms per stage':>13}")
    for N in args.sizes:
        grid = np.linspace(0.0, 1.0, N)
        reference = median_time(lambda: drake.solve(grid), args.repeats)
        print(f"{N:5d} {'drake toppra':<32} {1e3 * reference:10.2f} {1.0:7.2f} {1e3 * reference / (N - 1):13.3f}")
        for method, integrator, options in PLANNERS:
            elapsed = median_time(lambda: plan(problem.scenario, method, integrator, gridpoints=grid,
                                               problem=problem, **options), args.repeats)
            name = f"{method} {integrator}" + (" unchecked" if "torque_tolerance" in options else "")
            print(f"{N:5d} {name:<32} {1e3 * elapsed:10.2f} {elapsed / reference:7.2f} "
                  f"{1e3 * elapsed / (N - 1):13.3f}", flush=True)
    spatial_and_preparation(args.repeats, args.case)


def spatial_and_preparation(repeats, case, N=100):
    """The UR5 pair's LPP against Drake's Toppra on its welded alpha = (1, 0) problem, and a plan
    of a system seen for the first time (its problem built inside the call) against a cached one."""
    grid = np.linspace(0.0, 1.0, N)
    ur5 = CmmsProblem(ur5_pair(velocity_limits=None))
    drake = DrakeToppraBaseline(ur5.system, (1.0, 0.0), ur5)
    reference = median_time(lambda: drake.solve(grid), repeats)
    lpp = median_time(lambda: plan(ur5.system, "lpp", gridpoints=grid, problem=ur5), repeats)
    print(f"UR5 pair, N = {N}: Drake Toppra (arm A carries) {1e3 * reference:.1f} ms, LPP {1e3 * lpp:.1f} ms, "
          f"ratio {lpp / reference:.2f}")
    cached = CmmsProblem(paper_scenario(case))
    warm = median_time(lambda: plan(cached.scenario, "old", gridpoints=grid, problem=cached), repeats)
    masses = iter(np.linspace(1.5, 2.5, 1000))  # a new scenario each call: nothing cached
    cold = median_time(lambda: plan(paper_scenario(case, object_mass=float(next(masses))), "old", gridpoints=grid),
                       repeats)
    print(f"OLD, case {case}, N = {N}: cached problem {1e3 * warm:.1f} ms, new scenario {1e3 * cold:.1f} ms "
          f"({cold / warm:.2f} x)")


if __name__ == "__main__":
    main()
