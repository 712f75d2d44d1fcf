"""Workcell sweeps: traversal time and feasibility over grids of payloads, paths and limits.

``sweep(system, grid)`` plans every point of a grid of overrides with each method and returns one
row per (point, method) as a pandas ``DataFrame``. A point is rebuilt wherever it runs from
(builder, overrides), so only those travel to the workers: a local process pool (the default),
a Dask cluster (``executor=`` a ``dask.distributed.Client``) or this process (``"serial"``).
Points travel in batches; each worker thread keeps the :class:`~cmms_drake.bounds.CmmsProblem`
of the points it prepared (the methods of a point share one) in a small cache.

The local pool starts its workers with the "forkserver" method where the platform has it (else
"spawn"), never with "fork": importing numpy already starts a thread (OpenBLAS's), and a forked
child of a busy threaded process can deadlock. The forkserver (one per process, started with the
first pool) preloads this module, so that workers fork from a quiet process that has imported
pydrake once: they start in milliseconds instead of about a second each (multiprocessing's
forkserver preload list is process-wide; a sweep sets it to ``["__main__", "cmms_drake.sweeps"]``).
As with any such pool, the builder must be importable by the workers (a module-level function, or
a ``functools.partial`` of one), and a script that sweeps must guard its work with
``if __name__ == "__main__":``. Dask pickles by value (cloudpickle), so a builder defined in a
notebook works there.

pandas is imported when a frame is built, not with this module, so that workers (which only plan)
start without it.
"""

import ast
import concurrent.futures
from concurrent.futures.process import BrokenProcessPool
import contextlib
import functools
import importlib.util
import itertools
import json
import math
import multiprocessing
import numbers
import os
import pathlib
import pickle
import sys
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from cmms_drake.bounds import METHODS, CmmsProblem, check_alpha
from cmms_drake.dynamics import check_speed
from cmms_drake.errors import CmmsError, check_count, plain
from cmms_drake.planning import DISCRETIZATIONS, INTEGRATORS, _check_tolerance, check_gridpoints, plan
from cmms_drake.scenario import paper_scenario
from cmms_drake.system import as_system

DEFAULT_METHODS = ("lpp", "old", "fixed")
#: The plan() options a sweep passes on to every point (``alpha`` to "fixed" only).
PLAN_OPTIONS = ("alpha", "gridpoints", "discretization", "sdot_start", "sdot_end", "torque_tolerance",
                "max_refinements")
#: The columns after the overrides', in order.
RESULT_COLUMNS = ("method", "alpha", "traversal_time", "switching_points", "refinements", "torque_ratio",
                  "compute_time", "prepare_time", "error", "point")
#: Wall-clock columns: they vary between runs; every other column is deterministic.
TIMING_COLUMNS = ("compute_time", "prepare_time")
#: Problems each worker thread keeps (a point's methods share one; a repeated sweep reuses them).
CACHE_SIZE = 8
#: Automatic batches: about this many per worker (balance), at most MAX_BATCH points each.
BATCHES_PER_WORKER, MAX_BATCH = 16, 8


class SweepWorkerError(CmmsError):
    """A worker process died (``BrokenProcessPool``, Dask's ``KilledWorker``) before its points
    finished; the other points' rows were kept (and written to ``output``), so the sweep resumes.

    Attributes:
        points: the override dicts of the unfinished points, in grid order.
        frame: the rows of the points that finished (a ``DataFrame`` like ``sweep``'s).
    """

    def __init__(self, message, points=(), frame=None):
        super().__init__(message)
        self.points = list(points)
        self.frame = frame


class _Point(NamedTuple):
    index: int      # position in the grid
    overrides: dict
    key: str        # the overrides as JSON: how resume= recognizes the point
    methods: tuple  # the methods still to plan


class _Settings(NamedTuple):
    """What every point of a sweep shares."""
    builder: object
    integrator: str
    num_gridpoints: int
    options: dict


class _Batch(NamedTuple):
    settings: _Settings
    points: tuple


def sweep(system, grid, methods=DEFAULT_METHODS, integrator="reachability", num_gridpoints=100, executor=None,
          progress=True, output=None, resume=None, batch_size=None, **plan_options):
    """Plan every point of ``grid`` with each of ``methods``: one row per (point, method).

    Args:
        system: how to build a point's system: a paper case ("5.1", "5.2" or "5.3", meaning
            ``paper_scenario(case, **overrides)``) or a callable ``builder(**overrides)``
            returning a :class:`~cmms_drake.system.CooperativeSystem` or paper
            :class:`~cmms_drake.scenario.Scenario`, e.g. ``cmms_drake.three_planar_arms`` or
            ``functools.partial(cmms_drake.paper_scenario, "5.3")``. Workers rebuild each point
            from (builder, overrides), so the builder must pickle (see the module's notes).
        grid: a mapping from override names (what the builder accepts: ``object_mass`` kg,
            ``path_start``/``path_end`` (x, y) m, ``torque_limits`` N m,
            ``internal_force_limits``, ``path``, ``effort_limits``, ...) to sequences of values,
            swept as their Cartesian product (the first name varies slowest; ``{}`` is the one
            point of the builder's defaults); or a sequence of override dicts, the points.
        methods: planners from "lpp", "old" (two arms) and "fixed".
        integrator, num_gridpoints: as for :func:`~cmms_drake.planning.plan`.
        executor: None: a local process pool, one process per CPU this process may use; an int:
            a local pool of that many processes; "serial": in this process (debugging, tests);
            a ``concurrent.futures.Executor``; or a ``dask.distributed.Client`` (its workers need
            cmms_drake; use one thread per worker process: planning holds the GIL).
        progress: show a progress bar (tqdm) of the points.
        output: a ``.parquet`` (needs pyarrow) or ``.csv`` path, rewritten with the rows so far
            as batches finish (and at the end).
        resume: a result file of an earlier sweep of the same system and options (e.g. a partial
            ``output``): its rows of this grid's (point, method) pairs are kept, not planned again.
        batch_size: points per task (default: about 16 tasks per worker, at most 8 points each).
        plan_options: more :func:`~cmms_drake.planning.plan` options for every point (``alpha``,
            ``gridpoints``, ``discretization``, ``sdot_start``, ``sdot_end``, ``torque_tolerance``,
            ``max_refinements``); ``alpha`` is the split of "fixed" only (default: equal shares).

    Returns:
        A ``pandas.DataFrame``, rows in grid order then ``methods`` order, columns: one per
        override (its value; missing from a point's dict: None), then ``method``; ``alpha``
        (the fixed split: arm 1's share for two arms, else the K shares; else NaN);
        ``traversal_time`` (s); ``switching_points`` (tuple of s); ``refinements``;
        ``torque_ratio`` (``Plan.torque_ratio``); ``compute_time`` (s, planning with the point's
        problem given); ``prepare_time`` (s, building the point's ``CmmsProblem``, shared by its
        methods; 0 where the worker had it cached); ``error`` ("<class>: <message>" of the
        package's error where the point failed, else None: its times are then NaN); ``point``
        (the overrides as JSON). The same grid gives the same frame on every executor, except
        the :data:`TIMING_COLUMNS`.

    Raises:
        CmmsError: before any planning, a bad grid (an unknown override, an empty or non-sequence
            value list, a value the builder refuses: every point's system is built here), method,
            option, executor or file.
        SweepWorkerError: a worker died; names its unfinished points.
        Exception: any other exception (a bug, not the package's error) stops the sweep; it is
            re-raised with a note naming its grid point.
    """
    builder = _builder(system)
    methods = _check_methods(methods)
    _check_options(integrator, num_gridpoints, plan_options)
    overrides = _grid_points(grid)
    names = _names(overrides)
    _check_systems(builder, overrides, methods, plan_options.get("alpha"))
    if output is not None:
        _check_output(output)
    points = [_Point(i, point, _point_key(point), methods) for i, point in enumerate(overrides)]
    rows = {} if resume is None else _resumed(resume, points, methods)
    todo = [p._replace(methods=tuple(m for m in methods if (p.key, m) not in rows)) for p in points]
    todo = [p for p in todo if p.methods]
    settings = _Settings(builder, integrator, num_gridpoints, dict(plan_options))
    writer = functools.partial(_write, output, names, points, methods) if output is not None else None
    failed = _run(executor, settings, todo, rows, writer, progress, batch_size) if todo else []
    frame = _frame(names, [p for p in points if all((p.key, m) in rows for m in methods)], methods, rows)
    if writer is not None:
        writer(rows)
    if failed:
        raise _worker_error(failed, frame, output)
    return frame


def _builder(system):
    if isinstance(system, str):
        paper_scenario(system)  # an unknown case is the package's error here
        return functools.partial(paper_scenario, system)
    if not callable(system):
        raise CmmsError(f"sweep system must be a paper case ('5.1', '5.2', '5.3') or a builder(**overrides) "
                        f"callable (e.g. cmms_drake.three_planar_arms), got {type(system).__name__}")
    return system


def _check_methods(methods):
    if isinstance(methods, str):
        methods = (methods,)
    methods = tuple(methods)
    unknown = [m for m in methods if m not in METHODS]
    if not methods or unknown or len(set(methods)) < len(methods):
        raise CmmsError(f"sweep methods must be distinct ones of {METHODS}, got {plain(methods)}")
    return methods


def _check_options(integrator, num_gridpoints, options):
    """plan()'s checks of everything the points share (cheap: no problem is built)."""
    unknown = sorted(set(options) - set(PLAN_OPTIONS))
    if unknown:
        raise CmmsError(f"unknown sweep option(s) {unknown}; accepted: {list(PLAN_OPTIONS)} (the sweep "
                        "prepares every point's problem; sweep a system's path as the override 'path')")
    if integrator not in INTEGRATORS:
        raise CmmsError(f"unknown integrator {integrator!r}; expected one of {INTEGRATORS}")
    check_gridpoints(num_gridpoints, options.get("gridpoints"))
    if options.get("discretization", DISCRETIZATIONS[1]) not in DISCRETIZATIONS:
        raise CmmsError(f"unknown discretization {options['discretization']!r}; expected one of {DISCRETIZATIONS}")
    for name in ("sdot_start", "sdot_end"):
        check_speed(options.get(name, 0.0))
    check_count(options.get("max_refinements", 4), 0, "max_refinements must be a whole number >= 0")
    _check_tolerance(options.get("torque_tolerance", 1e-2))


def _grid_points(grid):
    """The grid's points as override dicts (values frozen: sequences become tuples)."""
    if isinstance(grid, Mapping):
        for name in grid:
            if not isinstance(name, str):
                raise CmmsError(f"sweep grid names must be override names (strings), got {plain(name)}")
        values = [_values(name, grid[name]) for name in grid]
        return [dict(zip(grid, combination)) for combination in itertools.product(*values)]
    points = list(grid) if isinstance(grid, (list, tuple)) else None
    if not points or not all(isinstance(p, Mapping) and all(isinstance(k, str) for k in p) for p in points):
        raise CmmsError("sweep grid must be a mapping {override name: sequence of values} or a non-empty "
                        f"sequence of override dicts, got {type(grid).__name__}")
    return [{name: _frozen(value) for name, value in point.items()} for point in points]


def _values(name, values):
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, (list, tuple, range, np.ndarray)):
        raise CmmsError(f"sweep grid values of {name!r} must be a sequence (list, tuple, range, array) of "
                        f"values, got {plain(values)}")
    if len(values) == 0:
        raise CmmsError(f"sweep grid values of {name!r} are empty: give at least one value")
    return [_frozen(value) for value in values]


def _frozen(value):
    """Lists and arrays become tuples (nested), numpy scalars Python numbers."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(_frozen(v) for v in value)
    return value.item() if isinstance(value, np.generic) else value


def _check_systems(builder, points, methods, alpha):
    """Build every point's system here: a bad override or value is the package's error now."""
    for index, overrides in enumerate(points):
        try:
            system = as_system(builder(**overrides))
            if "old" in methods and system.num_arms != 2:
                raise CmmsError(f"method 'old' is for two arms; this system has {system.num_arms}: "
                                "sweep methods=('lpp', 'fixed')")
            if alpha is not None:
                check_alpha(alpha, system.num_arms)
        except (CmmsError, TypeError) as error:
            raise CmmsError(f"sweep grid point {index} {overrides}: {error}") from error


def _names(points):
    """The override names of ``points`` in order of appearance: the frame's first columns."""
    names = list(dict.fromkeys(name for point in points for name in point))
    clash = sorted(set(names) & set(RESULT_COLUMNS))
    if clash:
        raise CmmsError(f"override name(s) {clash} clash with the sweep's result columns {list(RESULT_COLUMNS)}")
    return names


def _check_output(output):
    suffix = pathlib.Path(output).suffix
    if suffix not in (".parquet", ".csv"):
        raise CmmsError(f"sweep output must end in .parquet or .csv, got {str(output)!r}")
    if suffix == ".parquet" and importlib.util.find_spec("pyarrow") is None:
        raise CmmsError(f"writing {str(output)!r} needs pyarrow (pip install pyarrow): or give a .csv output")


def _point_key(overrides):
    """The overrides as JSON (sorted names), how a result file names its point."""
    return json.dumps(overrides, sort_keys=True, default=repr)


def _run(executor, settings, todo, rows, writer, progress, batch_size):
    """Plan ``todo`` into ``rows`` {(point key, method): row}; returns the points whose worker died."""
    failed = []
    with _executor(executor, len(todo)) as (runner, workers), \
            tqdm(total=len(todo), unit="point", desc="sweep", disable=not progress) as bar:
        for batch, outcome in _outcomes(runner, _batches(settings, todo, workers, batch_size)):
            if isinstance(outcome, BaseException):
                if not _worker_died(outcome):
                    raise outcome
                failed += [(point, outcome) for point in batch.points]
                continue
            rows.update(((point.key, row["method"]), row) for point, point_rows in zip(batch.points, outcome)
                        for row in point_rows)
            bar.update(len(batch.points))
            if writer is not None:
                writer(rows)
    return sorted(failed, key=lambda item: item[0].index)


@contextlib.contextmanager
def _executor(executor, num_points):
    """(what runs the batches, how many workers it has); a local pool is shut down on exit."""
    if executor is None or (isinstance(executor, numbers.Integral) and not isinstance(executor, bool)):
        size = min(_cpus() if executor is None else check_count(executor, 1, "executor processes must be >= 1"),
                   max(num_points, 1))
        pool = concurrent.futures.ProcessPoolExecutor(size, mp_context=_pool_context())
        try:
            yield pool, size
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    elif isinstance(executor, str) and executor == "serial":
        yield "serial", 1
    elif isinstance(executor, concurrent.futures.Executor):
        yield executor, _cpus()
    elif _is_dask_client(executor):
        yield executor, max(1, sum(executor.nthreads().values()))
    else:
        raise CmmsError(f"sweep executor must be None, a number of processes, 'serial', a concurrent.futures."
                        f"Executor or a dask.distributed.Client, got {plain(executor)}")


def _pool_context():
    """forkserver (its server imports cmms_drake once: workers start in milliseconds), else spawn."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["__main__", __name__])
    return context


def _cpus():
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _is_dask_client(executor):
    distributed = sys.modules.get("distributed")
    return distributed is not None and isinstance(executor, distributed.Client)


def _batches(settings, todo, workers, batch_size):
    if batch_size is None:
        batch_size = min(MAX_BATCH, max(1, math.ceil(len(todo) / (BATCHES_PER_WORKER * workers))))
    size = check_count(batch_size, 1, "batch_size must be a whole number >= 1")
    return [_Batch(settings, tuple(todo[i:i + size])) for i in range(0, len(todo), size)]


def _outcomes(runner, batches):
    """(batch, its rows or the exception it raised) as the batches finish; cancels the rest on exit."""
    if runner == "serial":
        yield from ((batch, _run_batch(batch)) for batch in batches)
        return
    if _is_dask_client(runner):
        submit, completed = functools.partial(runner.submit, pure=False), sys.modules["distributed"].as_completed
    else:
        submit, completed = runner.submit, concurrent.futures.as_completed
    futures = {submit(_run_batch, batch): batch for batch in batches}
    try:
        for future in completed(list(futures)):
            try:
                yield futures[future], future.result()
            except Exception as error:  # handed on: a dead worker is recorded, anything else raised
                yield futures[future], error
    finally:
        for future in futures:
            future.cancel()


def _worker_died(error):
    killed = getattr(sys.modules.get("distributed"), "KilledWorker", None)
    return isinstance(error, BrokenProcessPool) or (killed is not None and isinstance(error, killed))


def _worker_error(failed, frame, output):
    points = [point.overrides for point, _ in failed]
    cause = failed[0][1]
    where = (f"the finished rows are in {output}: run again with resume={str(output)!r}" if output is not None
             else "pass output= (and later resume=) to keep the finished rows")
    shown = ", ".join(map(str, points[:3])) + (f" and {len(points) - 3} more (see .points)" if len(points) > 3 else "")
    return SweepWorkerError(f"a sweep worker died ({type(cause).__name__}: {cause}) before {len(points)} "
                            f"point(s) finished: {shown}; {where}", points, frame)


# -- in the workers -------------------------------------------------------------------------------

_LOCAL = threading.local()


def _run_batch(batch):
    """[rows of each point of ``batch``] (one row dict per method); runs in a worker."""
    results = []
    for point in batch.points:
        try:
            results.append(_point_rows(batch.settings, point))
        except Exception as error:  # not the package's error: a bug, which stops the sweep
            error.__notes__ = [*getattr(error, "__notes__", ()),
                               f"in cmms_drake.sweeps at grid point {point.index}: {point.overrides}"]
            raise
    return results


def _point_rows(settings, point):
    started = time.perf_counter()
    system = settings.builder(**point.overrides)
    num_arms = as_system(system).num_arms
    splits = {method: _split(settings.options.get("alpha"), method, num_arms) for method in point.methods}
    try:
        problem, prepare_time = _prepared(settings.builder, point, system)
    except CmmsError as error:
        elapsed = time.perf_counter() - started
        return [_error_row(m, _reported(splits[m], num_arms), error, 0.0, elapsed) for m in point.methods]
    return [_planned(settings, m, splits[m], problem, prepare_time) for m in point.methods]


def _prepared(builder, point, system):
    """The point's CmmsProblem (from this thread's cache if it holds it) and the seconds it took to build."""
    cache = getattr(_LOCAL, "problems", None)
    if cache is None:
        cache = _LOCAL.problems = OrderedDict()
    key = (_builder_key(builder), point.key)
    if key in cache:
        cache.move_to_end(key)
        return cache[key], 0.0
    started = time.perf_counter()
    problem = CmmsProblem(system)
    if key[0] is not None:
        cache[key] = problem
        if len(cache) > CACHE_SIZE:
            cache.popitem(last=False)
    return problem, time.perf_counter() - started


def _builder_key(builder):
    """The builder's pickle (equal for equal builders in every batch), or None (not cached) without one."""
    for module in (pickle, sys.modules.get("cloudpickle")):
        with contextlib.suppress(Exception):
            return module.dumps(builder)
    return None


def _split(alpha, method, num_arms):
    """The load split a "fixed" row plans with (``alpha``, default equal shares), else None."""
    if method != "fixed":
        return None
    if alpha is not None:
        return alpha
    return 0.5 if num_arms == 2 else (1.0 / num_arms,) * num_arms


def _reported(alpha, num_arms):
    """A split as a row reports it (as plan() does): arm 1's share for two arms, else the K shares."""
    if alpha is None:
        return None
    shares = check_alpha(alpha, num_arms)
    return shares[0] if num_arms == 2 else shares


def _planned(settings, method, alpha, problem, prepare_time):
    options = {name: value for name, value in settings.options.items() if name != "alpha"}
    if alpha is not None:
        options["alpha"] = alpha
    reported = _reported(alpha, problem.system.num_arms)
    started = time.perf_counter()
    try:
        result = plan(problem.scenario, method, settings.integrator, settings.num_gridpoints, problem=problem,
                      **options)
    except CmmsError as error:
        return _error_row(method, reported, error, time.perf_counter() - started, prepare_time)
    return dict(method=method, alpha=reported, traversal_time=result.traversal_time,
                switching_points=tuple(float(s) for s in result.switching_points),
                refinements=result.refinements,
                torque_ratio=math.nan if result.torque_ratio is None else float(result.torque_ratio),
                compute_time=result.compute_time, prepare_time=prepare_time, error=None)


def _error_row(method, alpha, error, compute_time, prepare_time):
    return dict(method=method, alpha=alpha, traversal_time=math.nan, switching_points=None, refinements=None,
                torque_ratio=math.nan, compute_time=compute_time, prepare_time=prepare_time,
                error=f"{type(error).__name__}: {error}")


# -- frames and files -----------------------------------------------------------------------------

def _frame(names, points, methods, rows):
    """The DataFrame of ``points`` (grid order) x ``methods`` from ``rows`` {(point key, method): row}."""
    import pandas as pd
    records = [{**{name: point.overrides.get(name) for name in names}, **rows[point.key, method],
                "point": point.key} for point in points for method in methods]
    frame = pd.DataFrame.from_records(records, columns=[*names, *RESULT_COLUMNS])
    for name in ("switching_points", "error"):  # None where missing, not NaN
        frame[name] = pd.Series([record[name] for record in records], index=frame.index, dtype=object)
    two_arms = all(record["alpha"] is None or isinstance(record["alpha"], float) for record in records)
    return frame.astype({"refinements": "Int64", "alpha": float if two_arms else object})


def _write(path, names, points, methods, rows):
    """Rewrite ``path`` (.parquet or .csv) with the points of ``rows`` whose every method is done."""
    done = [p for p in points if all((p.key, m) in rows for m in methods)]
    frame = _frame(names, done, methods, rows)
    path = pathlib.Path(path)
    partial = path.with_name(path.name + ".partial")  # then renamed: an interruption leaves the last file whole
    if path.suffix == ".parquet":
        _stored(frame, names).to_parquet(partial, index=False)
    else:
        frame.to_csv(partial, index=False)
    os.replace(partial, path)


def _stored(frame, names):
    """``frame`` with override values Parquet cannot hold (objects other than numbers, strings, None
    and nested tuples of them) as their repr."""
    def storable(value):
        if isinstance(value, tuple):
            return all(storable(v) for v in value)
        return value is None or isinstance(value, (numbers.Real, str))
    stored = frame.copy()
    for name in names:
        if stored[name].dtype == object and not all(storable(v) for v in stored[name]):
            stored[name] = stored[name].map(repr)
    return stored


def _resumed(path, points, methods):
    """The rows of a result file {(point key, method): row} for this sweep's points and methods."""
    import pandas as pd
    path = pathlib.Path(path)
    if not path.is_file():
        raise CmmsError(f"resume: no result file {str(path)!r}")
    try:
        # CSV as text: Python's float() reads back exactly what repr() wrote
        frame = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(
            path, dtype=str, keep_default_na=False)
    except (ImportError, ValueError, OSError) as error:
        raise CmmsError(f"resume: cannot read {str(path)!r}: {error}") from None
    missing = sorted(set(RESULT_COLUMNS) - set(frame.columns))
    if missing:
        raise CmmsError(f"resume: {str(path)!r} is not a sweep result file (no column(s) {missing})")
    keys = {point.key for point in points}
    return {(record["point"], record["method"]): _read_row(record)
            for record in frame[list(RESULT_COLUMNS)].to_dict("records")
            if record["point"] in keys and record["method"] in methods}


def _read_row(record):
    """A row as the sweep made it, from a file's record (CSV: all text; Parquet: typed, arrays)."""
    import pandas as pd

    def missing(value):
        return np.ndim(value) == 0 and (value is None or value == "" or bool(pd.isna(value)))

    def number(value):
        return math.nan if missing(value) else float(value)

    def numbers_of(value):
        value = None if missing(value) else ast.literal_eval(value) if isinstance(value, str) else value
        return None if value is None else tuple(float(v) for v in value) if np.ndim(value) else float(value)
    return dict(method=str(record["method"]), alpha=numbers_of(record["alpha"]),
                traversal_time=number(record["traversal_time"]),
                switching_points=numbers_of(record["switching_points"]),
                refinements=None if missing(record["refinements"]) else int(record["refinements"]),
                torque_ratio=number(record["torque_ratio"]), compute_time=number(record["compute_time"]),
                prepare_time=number(record["prepare_time"]),
                error=None if missing(record["error"]) else str(record["error"]))
