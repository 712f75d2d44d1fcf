"""The built-in systems side by side: traversal times per method, Drake's Toppra on the one-arm
splits, planning times and the closed-chain simulation's tracking.

    python benchmarks/systems_report.py [--gridpoints 100] [--no-simulation]
"""

import argparse
import time

import numpy as np

import cmms_drake
from cmms_drake.drake_toppra import DrakeToppraBaseline

SYSTEMS = {
    "paper 5.1": lambda: cmms_drake.paper_scenario("5.1"),
    "paper 5.1, 2.5 rad/s, 40 rad/s^2": lambda: cmms_drake.paper_scenario(
        "5.1", velocity_limits=((2.5,) * 3,) * 2, acceleration_limits=((40.0,) * 3,) * 2),
    "three planar arms": cmms_drake.three_planar_arms,
    "UR5 pair, torque limits only": lambda: cmms_drake.ur5_pair(velocity_limits=None),
    "UR5 pair, URDF velocity limits": cmms_drake.ur5_pair,
}


def methods(num_arms):
    equal = 0.5 if num_arms == 2 else (1.0 / num_arms,) * num_arms
    one = 1.0 if num_arms == 2 else (1.0,) + (0.0,) * (num_arms - 1)
    return [("lpp", None), ("old", None), ("fixed", equal), ("fixed", one)]


def report(name, system, grid, simulate):
    problem = cmms_drake.CmmsProblem(system)
    print(f"\n{name}")
    for method, alpha in methods(problem.system.num_arms):
        options = {} if alpha is None else {"alpha": alpha}
        started = time.perf_counter()
        result = cmms_drake.plan(problem.scenario, method, gridpoints=grid, problem=problem, **options)
        elapsed = time.perf_counter() - started
        check = cmms_drake.check_plan(result, 10)
        line = (f"  {method:5} {str(alpha or ''):28} {1e3 * result.traversal_time:8.2f} ms  plan {1e3 * elapsed:7.1f} ms"
                f"  check: torque {check.torque_ratio:.4f} velocity {check.velocity_ratio:.4f}")
        if method == "fixed" and max(np.atleast_1d(alpha)) == 1.0:
            drake = DrakeToppraBaseline(problem.scenario, alpha, problem).solve(grid)
            line += f"  Drake Toppra {1e3 * drake.traversal_time:.2f} ms ({result.traversal_time / drake.traversal_time - 1:+.1e})"
        print(line)
        if simulate and method == "lpp":
            run = cmms_drake.simulate(result, time_step=5e-4)
            print(f"  simulation (LPP, 0.5 ms steps): max tracking error {1e3 * run.max_tracking_error:.2f} mm")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gridpoints", type=int, default=100)
    parser.add_argument("--no-simulation", action="store_true")
    args = parser.parse_args()
    grid = np.linspace(0.0, 1.0, args.gridpoints + 1)
    for name, make in SYSTEMS.items():
        report(name, make(), grid, not args.no_simulation)


if __name__ == "__main__":
    main()
