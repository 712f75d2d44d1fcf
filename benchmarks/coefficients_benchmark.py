"""Eq. (5)-(6) coefficients: PathDynamics (the plant, point by point) against SymbolicCoefficients.

    python benchmarks/coefficients_benchmark.py [--repeats 7] [--sizes 101 401]

For each system: the cold build of the generated functions (cache cleared), then per
size m the median wall time of

* ``evaluate_many``: PathDynamics.evaluate_many(s), all of it;
* ``plant terms``: its per-point Drake calls alone (M, bias, gravity, Jacobians);
* ``symbolic``: SymbolicCoefficients.evaluate on the same (q, X_WO, V1, V2);
* ``paths``: the joint and object paths at s, which both need;
* ``with symbolic``: evaluate_many as it would be with SymbolicCoefficients (the paths, the
  generated functions and the list of DynamicsCoefficients; :func:`evaluate_many`).

Machines are shared and noisy: read the ratios, not the times.
"""

import argparse
import time

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from cmms_drake import CmmsProblem, MissingExtraError, paper_scenario, three_planar_arms, ur5_pair
from cmms_drake.symbolic_dynamics import SymbolicCoefficients, clear_cache
from planning_benchmark import median_time  # this folder's, run as a script

SYSTEMS = (("paper 5.1", lambda: paper_scenario("5.1")), ("three planar arms", three_planar_arms),
           ("UR5 pair", lambda: ur5_pair(velocity_limits=None)))


def evaluate_with(dynamics, symbolic, s):
    """PathDynamics.evaluate_many with the coefficients from ``symbolic`` (None: the plant's calls)."""
    saved, dynamics._symbolic = dynamics._symbolic, symbolic
    try:
        return dynamics.evaluate_many(s)
    finally:
        dynamics._symbolic = saved


def relative_difference(c, d):
    """The largest difference of two DynamicsCoefficients' terms, relative to the term's size."""
    def terms(x):
        return [x.a, x.b, x.g, np.hstack(x.J), x.B, x.H, x.c_v, x.c_g]
    return max(np.abs(u - v).max() / max(1.0, np.abs(v).max()) for u, v in zip(terms(c), terms(d)))


def bench(name, system, sizes, repeats):
    dynamics = CmmsProblem(system).dynamics
    clear_cache()
    started = time.perf_counter()
    symbolic = SymbolicCoefficients.of(dynamics)
    cold = time.perf_counter() - started
    warm = median_time(lambda: SymbolicCoefficients.of(dynamics), repeats)
    functions = {id(f): f for f in symbolic.functions}.values()
    lines = sum(f.source.count("\n") for f in functions)
    print(f"{name}: {dynamics.num_joints} joints, {len(functions)} generated function(s) of {lines} lines; "
          f"build cold {1e3 * cold:.0f} ms, cached {1e3 * warm:.1f} ms")
    for m in sizes:
        s = np.linspace(0.0, 1.0, m)

        def paths():
            points, joints = dynamics.pose_path.evaluate_many(s), dynamics.joint_path.evaluate_many(s)
            return points, joints, *dynamics._path_velocities(points, joints.dq, joints.ddq)

        points, joints, V1, V2 = paths()
        difference = max(relative_difference(c, d) for c, d in
                         zip(evaluate_with(dynamics, symbolic, s), evaluate_with(dynamics, None, s)))
        poses = [RigidTransform(RotationMatrix(R), p) for R, p in zip(points.R, points.p)]
        B = np.tile(np.eye(6), (dynamics.system.num_arms, 1, 1))

        def plant_terms():
            for k in range(m):
                dynamics._drake_terms(joints.q[k], poses[k], V1[k], V2[k], B)

        times = {"evaluate_many": median_time(lambda: evaluate_with(dynamics, None, s), repeats),
                 "plant terms": median_time(plant_terms, repeats),
                 "symbolic": median_time(lambda: symbolic.evaluate(joints.q, points.R, points.p, V1, V2),
                                         repeats),
                 "paths": median_time(paths, repeats),
                 "with symbolic": median_time(lambda: evaluate_with(dynamics, symbolic, s), repeats)}
        row = "  ".join(f"{key} {1e3 * value:.3f} ms" for key, value in times.items())
        print(f"  m = {m:4d}: {row}  (largest relative difference {difference:.1e})")
        print(f"    plant terms / symbolic {times['plant terms'] / times['symbolic']:.0f} x, "
              f"evaluate_many / with symbolic {times['evaluate_many'] / times['with symbolic']:.1f} x")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--sizes", type=int, nargs="+", default=[101, 401])
    args = parser.parse_args()
    for name, make in SYSTEMS:
        try:
            system = make()
        except MissingExtraError as error:
            print(f"{name}: skipped ({error})")
            continue
        bench(name, system, args.sizes, args.repeats)


if __name__ == "__main__":
    main()
