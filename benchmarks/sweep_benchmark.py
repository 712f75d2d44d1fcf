"""Wall time of a workcell sweep in this process, on a local pool and on a Dask LocalCluster.

    python benchmarks/sweep_benchmark.py [--workers 2] [--gridpoints 100] [--no-serial] [--no-cluster]

The sweep: the paper's pair (case 5.1), LPP and OLD, over 10 payloads (1 to 19 kg) x 20 path
ends (x 0.45 to 0.85 m, y 1.2 to 1.5 m): 200 points, 400 plans. For each executor it prints the
wall time and the share of the workers' time spent outside planning,

    (wall time x workers - planning) / (wall time x workers),

with planning = the rows' compute times plus each point's problem preparation (building its
CmmsProblem: what plan() does itself when no problem is given), and, second, without the
preparation (counting it as overhead too). The cluster's start-up is timed on its own. The
frames of all executors are checked equal (but for their timing columns).
"""

import argparse
import time

import numpy as np
import pandas as pd

from cmms_drake.sweeps import TIMING_COLUMNS, sweep

GRID = {"object_mass": [float(m) for m in np.arange(1.0, 20.0, 2.0)],
        "path_end": [(x, y) for x in (0.45, 0.55, 0.65, 0.75, 0.85) for y in (1.2, 1.3, 1.4, 1.5)]}
METHODS = ("lpp", "old")


def timed(executor, workers, gridpoints):
    """The frame of the sweep on ``executor``, its wall time (s) and its two overhead shares."""
    started = time.perf_counter()
    frame = sweep("5.1", GRID, METHODS, num_gridpoints=gridpoints, executor=executor, progress=False)
    wall = time.perf_counter() - started
    compute = frame["compute_time"].sum()
    prepare = frame.groupby("point", sort=False)["prepare_time"].first().sum()
    budget = wall * workers
    return frame, wall, (budget - compute - prepare) / budget, (budget - compute) / budget


def report(name, wall, outside, outside_with_preparation, serial_wall=None):
    speedup = "" if serial_wall is None else f"  speed-up {serial_wall / wall:4.2f}"
    print(f"{name:<24} {wall:7.1f} s   outside planning {100 * outside:5.1f} %   "
          f"(preparation counted as overhead: {100 * outside_with_preparation:5.1f} %){speedup}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--gridpoints", type=int, default=100)
    parser.add_argument("--no-serial", action="store_true")
    parser.add_argument("--no-cluster", action="store_true")
    args = parser.parse_args()
    points = len(GRID["object_mass"]) * len(GRID["path_end"])
    print(f"case 5.1, {points} points x {METHODS}, {args.gridpoints} gridpoints, {args.workers} workers")
    frames, serial_wall = {}, None
    if not args.no_serial:
        frames["serial"], serial_wall, *shares = timed("serial", 1, args.gridpoints)
        report("serial (this process)", serial_wall, *shares)
        serial = frames["serial"]
        print(f"  {serial['error'].notna().sum()} of {len(serial)} rows failed; planning "
              f"{serial['compute_time'].mean() * 1e3:.0f} ms a row, preparation "
              f"{serial.groupby('point')['prepare_time'].first().mean() * 1e3:.0f} ms a point")
    frames["pool"], wall, *shares = timed(args.workers, args.workers, args.gridpoints)
    report(f"local pool ({args.workers} processes)", wall, *shares, serial_wall)
    if not args.no_cluster:
        from distributed import Client, LocalCluster
        started = time.perf_counter()
        with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as cluster, Client(cluster) as client:
            print(f"  (LocalCluster started in {time.perf_counter() - started:.1f} s)")
            frames["cluster"], wall, *shares = timed(client, args.workers, args.gridpoints)
            report(f"LocalCluster ({args.workers} x 1 thread)", wall, *shares, serial_wall)
    reference = next(iter(frames.values())).drop(columns=list(TIMING_COLUMNS))
    for frame in frames.values():
        pd.testing.assert_frame_equal(frame.drop(columns=list(TIMING_COLUMNS)), reference)
    print(f"frames equal across {', '.join(frames)} (but for {TIMING_COLUMNS})")


if __name__ == "__main__":
    main()
