"""``cmms-sweep``: a workcell sweep (:func:`cmms_drake.sweeps.sweep`) from the command line.

    cmms-sweep --case 5.1 --grid object_mass=2,4,8 --grid path_end=0.6:1.4,0.7:1.4 --methods lpp,old

A ``--grid NAME=VALUES`` entry is a comma-separated list of values, each a number, ``none``, a
word, or a tuple of them joined by ``:`` (``0.6:1.4`` is (0.6, 1.4)); or a JSON list
(``'torque_limits=[[[100,80,50],[70,50,30]]]'``). ``--grid-file`` reads a JSON (or, with PyYAML,
YAML) file holding such a mapping, or a list of override dicts. The results go to
``OUTPUT/sweep.parquet`` (``.csv`` without pyarrow, or with ``--csv``), rewritten as points
finish, and the figures of :mod:`cmms_drake.sweep_plots` beside them: a map per method over two
swept axes, or the times against one (``--map X Y`` and ``--plot X`` choose).
"""

import argparse
import contextlib
import functools
import importlib.util
import json
import math
import os
import pathlib
import sys
import time

from cmms_drake import examples
from cmms_drake.errors import CmmsError, plain
from cmms_drake.sweeps import DEFAULT_METHODS, RESULT_COLUMNS, sweep
from cmms_drake.system import as_system

CASES = ("5.1", "5.2", "5.3")
#: The built-in systems --system names (the paper's pair is --case).
SYSTEMS = ("three_planar_arms", "ur5_pair")


def parser():
    p = argparse.ArgumentParser(
        prog="cmms-sweep", description="Traversal time and feasibility over a grid of overrides (payloads, "
                                       "paths, limits), on a local process pool or a Dask cluster.")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--case", choices=CASES, help="the paper's pair of Sec. CASE (default 5.1)")
    which.add_argument("--system", choices=SYSTEMS, help="a built-in system of cmms_drake.examples")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=VALUES",
                   help="an override and its values (repeat: the sweep is their product), e.g. object_mass=1,2,3 "
                        "or path_end=0.6:1.4,0.7:1.4")
    p.add_argument("--grid-file", metavar="FILE", help="a JSON (or YAML) grid: {name: [values]} or [{name: value}]")
    p.add_argument("--methods", help="comma-separated methods (default lpp,old,fixed; lpp,fixed beyond two arms)")
    p.add_argument("--alpha", type=float, help="load share of arm 1 for 'fixed' (default: equal shares)")
    p.add_argument("--integrator", choices=("reachability", "switching"), default="reachability")
    p.add_argument("--gridpoints", type=int, default=100, help="uniform gridpoints in s (default 100)")
    p.add_argument("--output", default="cmms_sweep", help="output folder (default ./cmms_sweep)")
    p.add_argument("--csv", action="store_true", help="write CSV even where pyarrow could write Parquet")
    run = p.add_mutually_exclusive_group()
    run.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (needs dask[distributed])")
    run.add_argument("--workers", type=int, help="local processes (default: one per CPU)")
    run.add_argument("--serial", action="store_true", help="run in this process")
    p.add_argument("--resume", metavar="FILE", help="a partial result file: its points are not planned again")
    p.add_argument("--map", nargs=2, metavar=("X", "Y"), help="map axes (column or name[i]); default: the two "
                                                               "swept axes, if there are two")
    p.add_argument("--plot", metavar="X", help="time plot axis; default: the swept axis, if there is one")
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv=None):
    """Run ``cmms-sweep`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    args = parser().parse_args(argv)
    try:
        run(args)
    except (CmmsError, OSError) as error:
        print(f"cmms-sweep: error: {error}", file=sys.stderr)
        return 2
    return 0


def run(args):
    """The sweep of ``args``: writes the results and figures; returns the frame."""
    builder = (args.case or "5.1") if args.system is None else getattr(examples, args.system)
    grid = read_grid(args.grid_file, args.grid)
    methods = tuple(m.strip() for m in args.methods.split(",")) if args.methods else _default_methods(builder)
    os.makedirs(args.output, exist_ok=True)
    parquet = not args.csv and importlib.util.find_spec("pyarrow") is not None
    path = os.path.join(args.output, "sweep.parquet" if parquet else "sweep.csv")
    started = time.perf_counter()
    with _executor(args) as executor:
        frame = sweep(builder, grid, methods, args.integrator, args.gridpoints, executor=executor,
                      progress=not args.no_progress, output=path, resume=args.resume,
                      **({} if args.alpha is None else {"alpha": args.alpha}))
    written = [path] + ([] if args.no_plots else _figures(frame, methods, args))
    failed = int(frame["error"].notna().sum())
    print(f"cmms-sweep: {len(frame) // len(methods)} points x {len(methods)} methods in "
          f"{time.perf_counter() - started:.1f} s ({failed} rows failed); wrote {', '.join(written)}")
    return frame


def _default_methods(builder):
    system = examples.paper_pair(builder) if isinstance(builder, str) else builder()
    return DEFAULT_METHODS if as_system(system).num_arms == 2 else ("lpp", "fixed")


def read_grid(path, entries):
    """The grid of a ``--grid-file`` (or None) updated by ``--grid NAME=VALUES`` entries."""
    grid = {} if path is None else _grid_file(path)
    if entries and not isinstance(grid, dict):
        raise CmmsError(f"--grid entries add to a mapping grid; {path} holds a list of points")
    for entry in entries:
        name, equals, values = entry.partition("=")
        if not equals or not name.strip():
            raise CmmsError(f"--grid takes NAME=VALUES, got {plain(entry)}")
        grid[name.strip()] = parse_values(values)
    if not entries and path is None:
        raise CmmsError("give the grid: --grid NAME=VALUES (repeatable) or --grid-file FILE")
    return grid


def parse_values(text):
    """The values of one ``--grid`` entry: a JSON list, or comma-separated values (``a:b`` a tuple)."""
    if text.lstrip().startswith("["):
        try:
            values = json.loads(text)
        except ValueError as error:
            raise CmmsError(f"--grid values {text!r} are not a JSON list: {error}") from None
        if not isinstance(values, list):
            raise CmmsError(f"--grid values {text!r} must be a JSON list")
        return values
    items = [item.strip() for item in text.split(",")]
    if not all(items):
        raise CmmsError(f"--grid values {text!r} have an empty entry")
    return [_value(item) for item in items]


def _value(item):
    parts = [_scalar(part.strip()) for part in item.split(":")]
    return parts[0] if len(parts) == 1 else tuple(parts)


def _scalar(text):
    if text.lower() == "none":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def _grid_file(path):
    text = pathlib.Path(path).read_text()
    if pathlib.Path(path).suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise CmmsError(f"reading {path} needs PyYAML (pip install pyyaml), or give the grid as JSON") from None
        return yaml.safe_load(text)
    try:
        return json.loads(text)
    except ValueError as error:
        raise CmmsError(f"{path} is not JSON: {error}") from None


@contextlib.contextmanager
def _executor(args):
    if args.scheduler is None:
        yield "serial" if args.serial else args.workers
        return
    try:
        from distributed import Client
    except ImportError:
        raise CmmsError("--scheduler needs dask[distributed]: pip install 'cmms_drake[cluster]'") from None
    with Client(args.scheduler) as client:
        yield client


def _figures(frame, methods, args):
    """The map of each method and the time plot (chosen axes, else the swept ones); their paths."""
    from cmms_drake.sweep_plots import sweep_map, sweep_times
    names = [name for name in frame.columns if name not in RESULT_COLUMNS]
    axes = swept_axes(frame[names].to_dict("records"))
    mapped = args.map or (axes if len(axes) == 2 else None)
    plotted = args.plot or (axes[0] if len(axes) == 1 else None)
    figures = {f"sweep_map_{m}": functools.partial(sweep_map, frame, *mapped, method=m) for m in methods} \
        if mapped else {}
    if plotted:
        figures["sweep_times"] = functools.partial(sweep_times, frame, plotted)
    if not figures:
        print(f"cmms-sweep: {len(axes)} swept axes {axes}: choose the figures' axes with --map X Y or --plot X")
    paths = []
    for name, draw in figures.items():
        paths.append(os.path.join(args.output, f"{name}.png"))
        draw().savefig(paths[-1], dpi=110)
    return paths


def swept_axes(points):
    """The axes that vary over ``points`` (override dicts): an override's name, or "name[i]" for each
    varying entry i of an override of numeric tuples whose varying entries are swept as a product
    (path ends on a grid in x and y); other overrides (e.g. path ends along a line) are one axis
    of categories."""
    axes = []
    for name in dict.fromkeys(name for point in points for name in point):
        values = [point.get(name) for point in points]
        if len(set(map(repr, values))) > 1:
            axes += _entry_axes(name, values) or [name]
    return axes


def _entry_axes(name, values):
    """["name[i]", ...] of the varying entries of numeric tuples swept as a product, else []."""
    if not all(isinstance(v, tuple) and len(v) == len(values[0]) and all(map(_is_number, v)) for v in values):
        return []
    levels = [len({v[i] for v in values}) for i in range(len(values[0]))]
    varying = [i for i, count in enumerate(levels) if count > 1]
    return [f"{name}[{i}]" for i in varying] if math.prod(levels) == len(set(values)) else []


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


if __name__ == "__main__":
    sys.exit(main())
