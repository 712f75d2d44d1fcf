"""Planning time of cmms_drake against Drake's Toppra, measured in one process.

    python benchmarks/planning_benchmark.py [--repeats 7] [--sizes 100 400]

For each paper case it prints the median wall time of each planner (the problem, its plant
and joint path, prepared once per case, for ours and for Drake's alike; repeats interleaved)
and its ratio to Drake's Toppra on the alpha = 0 problem (the bar welded to arm 2, torque
limits only) at the same gridpoints. Our plans include their torque check between
gridpoints and plan()'s final checks (``torque_tolerance`` default) unless marked
"unchecked". Then the UR5 pair's LPP against Drake's Toppra on its welded alpha = 1 problem,
a plan's trajectories after planning, a plan of a scenario never seen before against a cached
one (case 5.1, and a new payload of the UR5 pair), and the first plan() of a fresh process with
and without the caches of compiled code.
Machines are shared and noisy: read the ratios, not the times.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from cmms_drake import CmmsProblem, paper_scenario, ur5_pair
from cmms_drake.drake_toppra import DrakeToppraBaseline
from cmms_drake.planning import plan

#: (method, integrator, options) per case: the issue's targets, and the unchecked plans for
#: the cost of the checks (Drake's Toppra has none).
PLANNERS = {
    "5.1": [("lpp", "reachability", {}), ("lpp", "reachability", {"torque_tolerance": None}),
            ("lpp", "switching", {}), ("old", "reachability", {}), ("old", "switching", {}),
            ("fixed", "reachability", {"alpha": 0.0})],
    "5.2": [("lpp", "reachability", {}), ("lpp", "switching", {})],
    "5.3": [("old", "reachability", {}), ("old", "switching", {}), ("lpp", "reachability", {})],
}


def median_times(runs, repeats):
    """The median wall time (s) of each of ``runs`` (functions), their repeats interleaved."""
    times = [[] for _ in runs]
    for run in runs:
        run()  # warm-up (compiled kernels, caches of the problem)
    for _ in range(repeats):
        for run, bucket in zip(runs, times):
            started = time.perf_counter()
            run()
            bucket.append(time.perf_counter() - started)
    return [statistics.median(bucket) for bucket in times]


def median_time(run, repeats):
    """The median wall time (s) of ``run`` over ``repeats`` calls (after one warm-up)."""
    return median_times([run], repeats)[0]


def point_times(problem, repeats, count=200):
    """The paper's own comparison: the cost of the bounds at one phase-plane point."""
    coefficients = problem.dynamics.evaluate(0.5)
    print(f"bounds at one phase-plane point (median of {repeats} x {count} calls):")
    runs = [lambda method=method, options=options: [
        problem.acceleration_bounds(0.5, 3.0, method, coefficients=coefficients, **options) for _ in range(count)]
        for method, options in (("lpp", {}), ("old", {}), ("fixed", {"alpha": 0.5}))]
    times = median_times(runs, repeats)
    for (method, elapsed) in zip(("lpp", "old", "fixed"), times):
        print(f"  {method:<6} {1e6 * elapsed / count:8.1f} us   {elapsed / times[0]:5.2f} x LPP")


def case_table(case, sizes, repeats):
    problem = CmmsProblem(paper_scenario(case))
    drake = DrakeToppraBaseline(problem.scenario, 0, problem)
    print(f"case {case}: median of {repeats}; ratio = time / Drake Toppra (alpha = 0, same gridpoints)")
    print(f"{'N':>5} {'planner':<34} {'median ms':>10} {'ratio':>7}")
    for N in sizes:
        grid = np.linspace(0.0, 1.0, N)
        runs = [lambda: drake.solve(grid)] + [
            lambda m=method, i=integrator, o=options: plan(problem.scenario, m, i, gridpoints=grid, problem=problem, **o)
            for method, integrator, options in PLANNERS[case]]
        times = median_times(runs, repeats)
        print(f"{N:5d} {'drake toppra':<34} {1e3 * times[0]:10.2f} {1.0:7.2f}")
        for (method, integrator, options), elapsed in zip(PLANNERS[case], times[1:]):
            name = f"{method} {integrator}" + (" unchecked" if "torque_tolerance" in options else "")
            print(f"{N:5d} {name:<34} {1e3 * elapsed:10.2f} {elapsed / times[0]:7.2f}", flush=True)


def spatial(repeats, N=100):
    """The UR5 pair's LPP against Drake's Toppra on its welded alpha = (1, 0) problem."""
    grid = np.linspace(0.0, 1.0, N)
    ur5 = CmmsProblem(ur5_pair(velocity_limits=None))
    drake = DrakeToppraBaseline(ur5.system, (1.0, 0.0), ur5)
    reference, lpp = median_times([lambda: drake.solve(grid),
                                   lambda: plan(ur5.system, "lpp", gridpoints=grid, problem=ur5)], repeats)
    print(f"UR5 pair, N = {N}: Drake Toppra (arm A carries) {1e3 * reference:.1f} ms, LPP {1e3 * lpp:.1f} ms, "
          f"ratio {lpp / reference:.2f}")


def trajectories(repeats, N=100):
    """A plan's trajectories after planning (what CmmsPlanner's output ports read): a fresh plan
    each repeat, then its positions and torques (their samples' wrenches and halvings)."""
    problem = CmmsProblem(paper_scenario("5.1"))
    grid = np.linspace(0.0, 1.0, N)

    def planned():
        return plan(problem.scenario, "lpp", gridpoints=grid, problem=problem)

    def planned_and_read():
        result = planned()
        return result.positions, result.torques

    planning, both = median_times([planned, planned_and_read], repeats)
    print(f"LPP, case 5.1, N = {N}: plan {1e3 * planning:.1f} ms; its positions and torque trajectories "
          f"{1e3 * (both - planning):.1f} ms more")


def new_scenarios(repeats, N=100):
    """plan() of a scenario seen for the first time (its problem built inside the call) against
    plan() with the problem cached, per method."""
    grid = np.linspace(0.0, 1.0, N)
    masses = iter(np.linspace(1.5, 2.5, 1000))  # a new scenario each call, for both: nothing cached
    for method in ("lpp", "old"):
        cached = CmmsProblem(paper_scenario("5.1"))
        warm, cold = median_times([
            lambda: plan(cached.scenario, method, gridpoints=grid, problem=cached),
            lambda: plan(paper_scenario("5.1", object_mass=float(next(masses))), method, gridpoints=grid)], repeats)
        print(f"{method.upper()}, case 5.1, N = {N}: cached problem {1e3 * warm:.1f} ms, new scenario "
              f"{1e3 * cold:.1f} ms ({cold / warm:.2f} x)")
    ur5 = ur5_pair(velocity_limits=None)
    cached = CmmsProblem(ur5)
    warm, cold = median_times([
        lambda: plan(ur5, "lpp", gridpoints=grid, problem=cached),
        lambda: plan(ur5_pair(velocity_limits=None, object_mass=float(next(masses)) + 2.0), "lpp",
                     gridpoints=grid)], repeats)
    print(f"LPP, UR5 pair, N = {N}: cached problem {1e3 * warm:.1f} ms, new payload {1e3 * cold:.1f} ms "
          f"({cold / warm:.2f} x)")


def first_plans():
    """The first plan() of a fresh process, import included, per method: with empty caches of
    compiled kernels and generated functions (a fresh install), then again with the caches it left."""
    for method in ("lpp", "old"):
        script = ("import time; t = time.perf_counter(); import cmms_drake; "
                  f"cmms_drake.plan(cmms_drake.paper_scenario('5.1'), {method!r}); print(time.perf_counter() - t)")
        with tempfile.TemporaryDirectory() as cache:
            environment = dict(os.environ, NUMBA_CACHE_DIR=cache, CMMS_DRAKE_CACHE_DIR=cache)
            times = [float(subprocess.run([sys.executable, "-c", script], env=environment, check=True,
                                          capture_output=True, text=True).stdout) for _ in range(2)]
        print(f"first {method.upper()} plan of a fresh process, import included: {times[0]:.1f} s with an "
              f"empty kernel cache (a fresh install), {times[1]:.1f} s with the cache")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 400])
    args = parser.parse_args()
    point_times(CmmsProblem(paper_scenario("5.1")), args.repeats)
    for case in PLANNERS:
        case_table(case, args.sizes, args.repeats)
    spatial(args.repeats)
    trajectories(args.repeats)
    new_scenarios(args.repeats)
    first_plans()


if __name__ == "__main__":
    main()
