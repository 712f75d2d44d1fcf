"""Workcell sweeps: rows equal plan() calls on every executor, bad grids, failures, resume, plots, CLI."""

import functools
import importlib
import json
import math
import multiprocessing
import os

import pandas as pd
import pytest

import cmms_drake
from cmms_drake.planning import plan
from cmms_drake.sweeps import TIMING_COLUMNS, SweepWorkerError, sweep
from cmms_drake.sweep_cli import main, swept_axes
from cmms_drake.sweep_plots import sweep_map, sweep_times

sweep_module = importlib.import_module("cmms_drake.sweeps")  # the module, even once cmms_drake exports sweep()
N = 30
#: 40 kg is beyond what the paper pair can hold at the start of its path.
GRID = {"object_mass": [2.0, 40.0], "path_end": [(0.65, 1.4), (0.6, 1.3)]}
METHODS = ("lpp", "old", "fixed")


def dying_paper_pair(**overrides):
    """The paper's pair, except that a worker process building a 13 kg point dies."""
    if overrides.get("object_mass") == 13.0 and multiprocessing.parent_process() is not None:
        os._exit(3)
    return cmms_drake.paper_scenario("5.1", **overrides)


def buggy_paper_pair(**overrides):
    """The paper's pair, except that a worker process building a 3 kg point meets a bug."""
    if overrides.get("object_mass") == 3.0 and multiprocessing.parent_process() is not None:
        raise ZeroDivisionError("a bug")
    return cmms_drake.paper_scenario("5.1", **overrides)


def without_timing(frame):
    return frame.drop(columns=list(TIMING_COLUMNS))


@pytest.fixture(scope="module")
def serial():
    return sweep("5.1", GRID, num_gridpoints=N, executor="serial", progress=False)


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed", reason="dask[distributed] (the 'cluster' extra) is not installed")
    import dask
    # a task whose worker dies is not retried: KilledWorker at once
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") \
            as cluster, distributed.Client(cluster) as client:
        yield client


def assert_rows_equal_plans(frame):
    """Every row against its own plan() call on a freshly built system."""
    assert len(frame) == 4 * len(METHODS)
    for row in frame.itertuples():
        options = {"alpha": 0.5} if row.method == "fixed" else {}
        system = cmms_drake.paper_scenario("5.1", object_mass=row.object_mass, path_end=row.path_end)
        try:
            result = plan(system, row.method, num_gridpoints=N, **options)
        except cmms_drake.CmmsError as error:
            assert row.error == f"{type(error).__name__}: {error}"
            assert math.isnan(row.traversal_time) and row.switching_points is None
            continue
        assert row.error is None
        assert row.traversal_time == pytest.approx(result.traversal_time, rel=1e-12, abs=0)
        assert row.switching_points == pytest.approx(tuple(result.switching_points), rel=1e-12, abs=0)
        assert row.refinements == result.refinements
        assert row.torque_ratio == pytest.approx(result.torque_ratio, rel=1e-12, abs=0)
        assert (row.alpha == 0.5) if row.method == "fixed" else math.isnan(row.alpha)


def test_serial_rows_equal_plan_calls(serial):
    assert list(serial.columns[:3]) == ["object_mass", "path_end", "method"]
    assert list(serial["method"]) == list(METHODS) * 4
    assert_rows_equal_plans(serial)
    # the methods of a point share one prepared problem
    assert serial.groupby("point", sort=False)["prepare_time"].nunique().eq(1).all()


def test_local_pool_rows_equal_plan_calls_and_serial(serial):
    pooled = sweep("5.1", GRID, num_gridpoints=N, executor=2, progress=False, batch_size=1)
    assert_rows_equal_plans(pooled)
    pd.testing.assert_frame_equal(without_timing(pooled), without_timing(serial))


def test_dask_cluster_rows_equal_plan_calls_and_serial(serial, dask_client):
    clustered = sweep("5.1", GRID, num_gridpoints=N, executor=dask_client, progress=False, batch_size=1)
    assert_rows_equal_plans(clustered)
    pd.testing.assert_frame_equal(without_timing(clustered), without_timing(serial))
    again = sweep("5.1", GRID, num_gridpoints=N, executor=dask_client, progress=False)
    pd.testing.assert_frame_equal(without_timing(again), without_timing(serial))


def test_a_repeated_sweep_reuses_each_thread_s_prepared_problems(serial):
    # (in one thread: on a cluster a point's next batch may run on a worker that has not met it)
    sweep("5.1", GRID, num_gridpoints=N, executor="serial", progress=False)
    again = sweep("5.1", GRID, num_gridpoints=N, executor="serial", progress=False)
    assert (again["prepare_time"] == 0.0).all()
    pd.testing.assert_frame_equal(without_timing(again), without_timing(serial))


def test_dask_reports_bugs_and_dead_workers_with_their_points(dask_client):
    with pytest.raises(ZeroDivisionError) as caught:
        sweep(buggy_paper_pair, {"object_mass": [2.0, 3.0]}, methods=("old",), num_gridpoints=N,
              executor=dask_client, progress=False)
    assert "grid point 1: {'object_mass': 3.0}" in caught.value.__notes__[-1]
    with pytest.raises(SweepWorkerError, match="KilledWorker") as caught:
        sweep(dying_paper_pair, {"object_mass": [2.0, 13.0]}, methods=("old",), num_gridpoints=N,
              executor=dask_client, progress=False, batch_size=1)
    assert caught.value.points == [{"object_mass": 13.0}]
    assert list(caught.value.frame["object_mass"]) == [2.0]


def test_infeasible_point_fills_the_error_column(serial):
    heavy = serial[serial["object_mass"] == 40.0]
    assert heavy["error"].str.startswith("InfeasibleError: the path is infeasible at s = ").all()
    assert heavy["traversal_time"].isna().all() and heavy["refinements"].isna().all()
    light = serial[serial["object_mass"] == 2.0]
    assert light["error"].isna().all() and (light["traversal_time"] > 0.2).all()


def test_explicit_points_and_a_builder_of_three_arms():
    frame = sweep(cmms_drake.three_planar_arms, [{"object_mass": 4.0}], methods=("lpp", "fixed"),
                  num_gridpoints=N, executor="serial", progress=False)
    fixed = plan(cmms_drake.three_planar_arms(object_mass=4.0), "fixed", num_gridpoints=N, alpha=(1 / 3,) * 3)
    assert frame["alpha"].tolist() == [None, (1 / 3,) * 3]
    assert frame["traversal_time"].iloc[1] == pytest.approx(fixed.traversal_time, rel=1e-12, abs=0)
    assert frame["traversal_time"].iloc[0] < frame["traversal_time"].iloc[1]


@pytest.mark.parametrize("system, grid, options, message", [
    ("5.1", {"mass": [1.0]}, {}, "unknown scenario override"),
    ("5.1", {"object_mass": []}, {}, "are empty"),
    ("5.1", {"object_mass": 2.0}, {}, "must be a sequence"),
    ("5.1", {"object_mass": ["heavy"]}, {}, "grid point 0 {'object_mass': 'heavy'}"),
    ("5.1", {"path_end": [(0.6, 1.4), (0.6,)]}, {}, "grid point 1"),
    ("5.1", [], {}, "non-empty sequence of override dicts"),
    ("5.9", {"object_mass": [1.0]}, {}, "unknown paper case"),
    ("5.1", {"object_mass": [1.0]}, {"problem": None}, "unknown sweep option"),
    ("5.1", {"object_mass": [1.0]}, {"methods": ("lpp", "toppra")}, "sweep methods must be"),
    ("5.1", {"object_mass": [1.0]}, {"executor": "threads"}, "sweep executor must be"),
    ("5.1", {"object_mass": [1.0]}, {"sdot_start": -1.0}, "path speed sdot must be finite and >= 0"),
    ("5.1", {"object_mass": [1.0]}, {"output": "results.xlsx"}, "must end in .parquet or .csv"),
    ("5.1", {"method": [1.0]}, {}, "clash with the sweep's result columns"),
    (cmms_drake.three_planar_arms, {"object_mass": [1.0]}, {}, "method 'old' is for two arms"),
    (cmms_drake.three_planar_arms, {"path_end": [(0.6, 1.4)]}, {}, "unknown override"),
])
def test_bad_grids_raise_before_any_work(system, grid, options, message, monkeypatch):
    def no_work(*args):
        raise AssertionError("a problem was prepared")
    monkeypatch.setattr(sweep_module, "CmmsProblem", no_work)
    options = {"executor": "serial", **options}
    with pytest.raises(cmms_drake.CmmsError, match=message.replace("(", r"\(").replace("[", r"\[")):
        sweep(system, grid, num_gridpoints=N, progress=False, **options)


def test_a_bug_stops_the_sweep_naming_its_point(monkeypatch):
    def buggy(system, method, *args, **options):
        if system.object_mass == 3.0:
            raise ZeroDivisionError("a bug")
        return plan(system, method, *args, **options)
    monkeypatch.setattr(sweep_module, "plan", buggy)
    with pytest.raises(ZeroDivisionError) as caught:
        sweep("5.1", {"object_mass": [2.0, 3.0]}, methods=("old",), num_gridpoints=N, executor="serial",
              progress=False)
    assert "grid point 1: {'object_mass': 3.0}" in caught.value.__notes__[-1]


def test_a_bug_in_a_worker_process_stops_the_sweep_naming_its_point():
    with pytest.raises(ZeroDivisionError) as caught:
        sweep(buggy_paper_pair, {"object_mass": [2.0, 3.0]}, methods=("old",), num_gridpoints=N, executor=2,
              progress=False)
    assert "grid point 1: {'object_mass': 3.0}" in caught.value.__notes__[-1]


def test_dead_worker_names_its_points_and_the_sweep_resumes(tmp_path, serial):
    output = tmp_path / "partial.csv"
    grid = {"object_mass": [2.0, 40.0, 13.0], "path_end": [(0.65, 1.4)]}
    with pytest.raises(SweepWorkerError, match="BrokenProcessPool") as caught:  # one process: in grid order
        sweep(dying_paper_pair, grid, methods=("old",), num_gridpoints=N, executor=1, progress=False,
              output=output, batch_size=1)
    assert caught.value.points == [{"object_mass": 13.0, "path_end": (0.65, 1.4)}]
    assert list(pd.read_csv(output)["object_mass"]) == list(caught.value.frame["object_mass"]) == [2.0, 40.0]
    resumed = sweep(dying_paper_pair, grid, methods=("old",), num_gridpoints=N, executor="serial",
                    progress=False, resume=output)
    reference = serial[(serial["method"] == "old") & (serial["path_end"] == (0.65, 1.4))]
    pd.testing.assert_frame_equal(without_timing(resumed.iloc[:2]), without_timing(reference).reset_index(drop=True))
    assert resumed["object_mass"].iloc[2] == 13.0 and resumed["error"].iloc[2] is None


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_resume_keeps_the_rows_already_there(tmp_path, serial, suffix, monkeypatch):
    if suffix == ".parquet":
        pytest.importorskip("pyarrow", reason="Parquet needs pyarrow")
    path = tmp_path / f"results{suffix}"
    first = sweep("5.1", {"object_mass": [40.0], "path_end": GRID["path_end"]}, num_gridpoints=N,
                  executor="serial", progress=False, output=path)
    planned = []
    monkeypatch.setattr(sweep_module, "plan", lambda system, *args, **kw: planned.append(system) or plan(
        system, *args, **kw))
    resumed = sweep("5.1", GRID, num_gridpoints=N, executor="serial", progress=False, output=path, resume=path)
    assert len(planned) == 2 * len(METHODS)  # only the 2 kg points
    pd.testing.assert_frame_equal(resumed.iloc[6:].reset_index(drop=True), first)
    pd.testing.assert_frame_equal(without_timing(resumed), without_timing(serial))
    reread = sweep("5.1", GRID, num_gridpoints=N, executor="serial", progress=False, resume=path)
    pd.testing.assert_frame_equal(reread, resumed)


def test_sweep_map_marks_the_infeasible_points(serial):
    figure = sweep_map(serial, "object_mass", "path_end[1]", method="lpp")
    ax = figure.axes[0]
    marks = [line for line in ax.get_lines() if line.get_label().startswith("InfeasibleError")]
    assert len(marks) == 1 and marks[0].get_label() == "InfeasibleError (2)"
    assert sorted(marks[0].get_xdata()) == [40.0, 40.0]
    assert ax.get_xlabel() == "object mass (kg)" and ax.get_ylabel() == "path end y (m)"
    with pytest.raises(cmms_drake.CmmsError, match="choose one with method="):
        sweep_map(serial, "object_mass", "path_end[1]")
    with pytest.raises(cmms_drake.CmmsError, match="several rows"):
        sweep_map(serial, "object_mass", "method", method="old")


def test_sweep_times_draws_a_line_per_method(serial):
    rows = serial[serial["path_end"] == (0.65, 1.4)]
    ax = sweep_times(rows, "object_mass").axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels == ["LPP", "LPP: InfeasibleError (1)", "OLD", "OLD: InfeasibleError (1)",
                      "FIXED", "FIXED: InfeasibleError (1)"]


def test_cli_writes_results_and_figures(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--grid", "object_mass=2,40", "--grid", "path_end=0.65:1.4", "--methods", "lpp,old",
                 "--gridpoints", str(N), "--serial", "--no-progress", "--csv", "--output", str(out)]) == 0
    frame = pd.read_csv(out / "sweep.csv")
    assert list(frame["method"]) == ["lpp", "old"] * 2 and frame["error"].notna().sum() == 2
    assert (out / "sweep_times.png").stat().st_size > 0
    grid_file = tmp_path / "grid.json"
    grid_file.write_text(json.dumps({"object_mass": [2.0, 40.0], "path_end": [[0.65, 1.4], [0.6, 1.3]]}))
    assert main(["--grid-file", str(grid_file), "--methods", "lpp,old", "--gridpoints", str(N), "--serial",
                 "--no-progress", "--csv", "--output", str(out), "--resume", str(out / "sweep.csv")]) == 0
    assert len(pd.read_csv(out / "sweep.csv")) == 8
    assert {p.name for p in out.glob("*.png")} == {"sweep_times.png", "sweep_map_lpp.png", "sweep_map_old.png"}

    assert main(["--grid", "mass=1", "--serial", "--output", str(out)]) == 2
    assert "unknown scenario override" in capsys.readouterr().err


def test_cli_finds_the_swept_axes():
    ends = [{"path_end": end, "object_mass": 2.0} for end in ((0.6, 1.4), (0.7, 1.4), (0.6, 1.5), (0.7, 1.5))]
    assert swept_axes(ends) == ["path_end[0]", "path_end[1]"]
    assert swept_axes(ends[:3]) == ["path_end"]  # not a product: the ends are categories
    assert swept_axes([{"object_mass": 1.0, "path_end": (0.6, 1.4)}, {"object_mass": 2.0, "path_end": (0.6, 1.3)}]) \
        == ["object_mass", "path_end[1]"]


def test_cli_parses_grid_values():
    from cmms_drake.sweep_cli import parse_values
    assert parse_values("1,2.5") == [1.0, 2.5]
    assert parse_values("0.6:1.4, 0.7:1.4") == [(0.6, 1.4), (0.7, 1.4)]
    assert parse_values("none,10:10") == [None, (10.0, 10.0)]
    assert parse_values("[[[100, 80, 50], [70, 50, 30]]]") == [[[100, 80, 50], [70, 50, 30]]]
    with pytest.raises(cmms_drake.CmmsError, match="empty entry"):
        parse_values("1,,2")


def test_paper_case_string_is_paper_scenario_of_that_case():
    frame = sweep("5.3", {"object_mass": [2.0]}, methods=("old",), num_gridpoints=N, executor="serial",
                  progress=False)
    same = sweep(functools.partial(cmms_drake.paper_scenario, "5.3"), {"object_mass": [2.0]}, methods=("old",),
                 num_gridpoints=N, executor="serial", progress=False)
    pd.testing.assert_frame_equal(without_timing(frame), without_timing(same))
    assert frame["traversal_time"].iloc[0] == pytest.approx(
        plan(cmms_drake.paper_scenario("5.3"), "old", num_gridpoints=N).traversal_time, rel=1e-12, abs=0)
