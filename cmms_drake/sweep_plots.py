"""Figures of a sweep's frame (see :func:`cmms_drake.sweeps.sweep`); each function returns its ``Figure``.

:func:`sweep_map`: a heat map of a value over two swept parameters, the failed points marked;
:func:`sweep_times`: a value against one swept parameter, one line per method.

An axis is a column of the frame (``"object_mass"``) or one entry of a tuple-valued column
(``"path_end[1]"``: the y of the path's end). Numeric axes are drawn to scale; others (e.g.
``internal_force_limits`` with None) as labelled categories. The figures draw on
``matplotlib.figure.Figure`` directly (constrained layout), so they work with any backend, Agg
included, and never open a window.
"""

import math
import numbers
import re

import numpy as np
from matplotlib.figure import Figure

from cmms_drake.errors import CmmsError

#: Axis and value labels with their units.
LABELS = {"traversal_time": "traversal time (s)", "compute_time": "compute time (s)",
          "prepare_time": "prepare time (s)", "torque_ratio": "torque ratio max |tau| / limit",
          "refinements": "refinements", "alpha": "alpha (share of arm 1)", "object_mass": "object mass (kg)",
          "path_start[0]": "path start x (m)", "path_start[1]": "path start y (m)",
          "path_end[0]": "path end x (m)", "path_end[1]": "path end y (m)",
          "grasp_separation": "grasp separation (m)"}
FAILURE_MARKERS = ("x", "+", "s", "^", "D")


def sweep_map(frame, x, y, value="traversal_time", method=None, cmap="viridis"):
    """A heat map of ``value`` over axes ``x`` and ``y`` for one method, failed points marked.

    Args:
        frame: a sweep's frame (or rows of it) with one row per (x, y) for ``method``.
        x, y: axes: column names, or "name[i]" for entry i of a tuple-valued column.
        value: a numeric column (default ``traversal_time``, s), or one the caller added.
        method: the method to draw (default: the frame's only one).
        cmap: a matplotlib colormap name.

    Returns:
        ``matplotlib.figure.Figure``: cells coloured by ``value`` (grey where it is NaN); every
        point whose ``error`` is set marked by its error class (legend: class and count).

    Raises:
        CmmsError: an unknown column, an ambiguous method, or several rows at one (x, y)
            (select a slice of the frame first).
    """
    rows = _method_rows(frame, method)
    xs, ys = _Axis(rows, x), _Axis(rows, y)
    cells = np.full((ys.size, xs.size), np.nan)
    filled = np.zeros(cells.shape, dtype=bool)
    for i, j, v in zip(xs.index, ys.index, _numbers(rows, value)):
        if filled[j, i]:
            raise CmmsError(f"sweep_map: several rows at {x} = {xs.levels[i]!r}, {y} = {ys.levels[j]!r}: "
                            "select one value of the other swept parameters first")
        cells[j, i], filled[j, i] = v, True
    figure = Figure(figsize=(6.4, 4.8), layout="constrained")
    ax = figure.add_subplot(facecolor="0.88")  # shows through the cells without a value
    mesh = ax.pcolormesh(xs.edges, ys.edges, np.ma.masked_invalid(cells), cmap=cmap)
    figure.colorbar(mesh, ax=ax, label=_label(value))
    _mark_failures(ax, xs.positions, ys.positions, rows["error"], colors=None)
    xs.label(ax.xaxis, x)
    ys.label(ax.yaxis, y)
    ax.set_title(f"{_label(value)}, {rows['method'].iloc[0].upper()}")
    if ax.get_legend_handles_labels()[0]:
        figure.legend(loc="outside lower center", ncols=3, fontsize=8)
    return figure


def sweep_times(frame, x, value="traversal_time", methods=None):
    """``value`` against the axis ``x``, one line per method; failed points marked below the lines.

    Args:
        frame: a sweep's frame (or rows of it) with one row per x for each method.
        x: the axis: a column name, or "name[i]" for entry i of a tuple-valued column.
        value: a numeric column (default ``traversal_time``, s).
        methods: the methods to draw (default: all the frame's, in its order).

    Returns:
        ``matplotlib.figure.Figure``.

    Raises:
        CmmsError: an unknown column or method, or several rows of a method at one x.
    """
    methods = list(dict.fromkeys(frame["method"])) if methods is None else list(methods)
    axis = _Axis(frame, x)
    figure = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = figure.add_subplot()
    for k, method in enumerate(methods):
        selected = (frame["method"] == method).to_numpy()
        if not selected.any():
            raise CmmsError(f"sweep_times: no rows of method {method!r}; the frame has {sorted(set(frame['method']))}")
        positions = axis.positions[selected]
        if len(set(positions)) < len(positions):
            raise CmmsError(f"sweep_times: several rows of {method!r} at one {x}: select one value of the other "
                            "swept parameters first")
        order = np.argsort(positions)
        line, = ax.plot(positions[order], _numbers(frame[selected], value)[order], "o-", ms=3, label=method.upper())
        _mark_failures(ax, positions, 0.03 + 0.04 * k, frame["error"][selected], colors=line.get_color(),
                       prefix=f"{method.upper()}: ")
    axis.label(ax.xaxis, x)
    ax.set_ylabel(_label(value))
    ax.legend(fontsize=8)
    return figure


def _method_rows(frame, method):
    present = list(dict.fromkeys(frame["method"]))
    if method is None:
        if len(present) != 1:
            raise CmmsError(f"sweep_map: the frame holds methods {present}: choose one with method=")
        return frame
    if method not in present:
        raise CmmsError(f"sweep_map: no rows of method {method!r}; the frame has {present}")
    return frame[frame["method"] == method]


def _numbers(rows, value):
    if value not in rows.columns:
        raise CmmsError(f"no column {value!r} in the sweep frame; columns: {list(rows.columns)}")
    try:
        return rows[value].to_numpy(dtype=float, na_value=np.nan)
    except (TypeError, ValueError):
        raise CmmsError(f"column {value!r} is not numeric: choose a numeric value to draw") from None


def _label(name):
    return LABELS.get(name, name)


class _Axis:
    """An axis's value in every row and its distinct levels, positions and cell edges.

    Attributes:
        levels: the distinct values (numbers: sorted; else in order of appearance).
        index: each row's level, shape (rows,).
        positions: each row's coordinate on the axis, shape (rows,).
        edges: the cells' boundaries, shape (levels + 1,).
    """

    def __init__(self, frame, spec):
        values = _axis_values(frame, spec)
        self.numeric = all(isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)
                           for v in values)
        keys = [float(v) for v in values] if self.numeric else [str(v) for v in values]
        self.levels = sorted(set(keys)) if self.numeric else list(dict.fromkeys(keys))
        where = {level: k for k, level in enumerate(self.levels)}
        self.index = np.array([where[key] for key in keys], dtype=int)
        centres = np.array(self.levels, dtype=float) if self.numeric else np.arange(len(self.levels), dtype=float)
        self.positions = centres[self.index]
        self.edges = _edges(centres)

    @property
    def size(self):
        return len(self.levels)

    def label(self, axis, spec):
        axis.set_label_text(_label(spec))
        if not self.numeric:
            axis.set_ticks(range(self.size), self.levels)


def _axis_values(frame, spec):
    match = re.fullmatch(r"(.+)\[(\d+)\]", spec)
    name, entry = (match[1], int(match[2])) if match else (spec, None)
    if name not in frame.columns:
        raise CmmsError(f"no column {name!r} in the sweep frame; columns: {list(frame.columns)}")
    values = frame[name].tolist()
    if entry is None:
        return values
    try:
        return [value[entry] for value in values]
    except (TypeError, IndexError, KeyError):
        raise CmmsError(f"axis {spec!r}: column {name!r} does not hold sequences of more than {entry} entries") \
            from None


def _edges(centres):
    """Cell boundaries halfway between sorted centres (shape (n,) -> (n + 1,)), half a step beyond the ends."""
    if centres.size == 1:
        return centres[0] + np.array([-0.5, 0.5])
    middle = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate([[2 * centres[0] - middle[0]], middle, [2 * centres[-1] - middle[-1]]])


def _mark_failures(ax, xs, ys, errors, colors, prefix=""):
    """A marker per error class at the failed points (ys a number: that height in axes units)."""
    classes = [None if e is None or (isinstance(e, float) and math.isnan(e)) else str(e).split(":")[0]
               for e in errors]
    for marker, name in zip(FAILURE_MARKERS * 4, dict.fromkeys(c for c in classes if c is not None)):
        failed = np.array([c == name for c in classes])
        at_bottom = np.ndim(ys) == 0
        ax.plot(xs[failed], np.full(failed.sum(), ys) if at_bottom else ys[failed], marker, ls="none",
                color=colors or "crimson", mew=1.5, clip_on=not at_bottom,
                transform=ax.get_xaxis_transform() if at_bottom else ax.transData,
                label=f"{prefix}{name} ({failed.sum()})")
