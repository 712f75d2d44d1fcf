"""Property-based fuzzing of the public API: every outcome is the package's error or a sound plan.

The promise checked here, for every input (however wrong):

* either ``cmms_drake.CmmsError`` (a ValueError subclass) with a non-empty message whose
  numbers are plain numbers (never ``np.float64(...)``/``array(...)`` reprs),
* or a result within its limits: a plan by ``check_plan(plan, 10)`` within 1 + its
  torque_tolerance (at least 1e-3, see WRENCH_INTERPOLATION) (torques, joint speeds, joint
  accelerations), with no NaN in traversal_time, sdot, sddot or the sampled trajectories
  (positions, velocities, torques, wrenches), and continuous joint paths (no step between
  consecutive samples larger than the planned joint velocities explain),
* never a bare exception from numpy/Drake (IndexError, TypeError, RuntimeError, ...),
  never a hang (each example has a wall-clock watchdog).

CI runs are reproducible (``derandomize=True``, fixed example counts). A larger randomized
run::

    CMMS_FUZZ_EXAMPLES=500 CMMS_FUZZ_RANDOM=1 pytest -q tests/test_fuzz.py

``CMMS_FUZZ_EXAMPLES`` scales every test's example count (the default counts are for
CI: about four minutes on a loaded 2-core machine); ``CMMS_FUZZ_RANDOM=1`` switches
derandomize off (new examples every run; hypothesis prints the seed of a failure, and
``--hypothesis-seed=N`` replays it). ``CMMS_FUZZ_TIMEOUT`` (s, default 60) is the per-example
watchdog. ``CMMS_FUZZ_SURVEY=path.json`` records defects instead of failing on the first (every
example runs; outcome counts and one example of each defect class, keyed by exception type and
the package frame it came from, are written to the file) -- for triage, not for CI.
"""

import atexit
import json
import math
import os
import re
import signal
import threading
import traceback

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings, strategies as st
from hypothesis.errors import UnsatisfiedAssumption

import cmms_drake
from cmms_drake import CmmsError, ObjectPath, PathPoint, check_plan, paper_scenario
from cmms_drake.bounds import acceleration_bounds as _acceleration_bounds
from cmms_drake.planning import plan as _planner  # the planner itself (conftest wraps cmms_drake.plan)
from cmms_drake.simulation import simulate as _simulate

_SCALE = os.environ.get("CMMS_FUZZ_EXAMPLES")
_RANDOM = os.environ.get("CMMS_FUZZ_RANDOM", "") not in ("", "0")
_TIMEOUT = float(os.environ.get("CMMS_FUZZ_TIMEOUT", "60"))
#: How far check_plan may find a plan past its limits where its torque_tolerance is smaller: the
#: plan's wrenches are linear between its samples (a tolerance of 0 cannot hold there).
WRENCH_INTERPOLATION = 1e-3
#: What a message must not show: numpy reprs of numbers.
NUMPY_REPR = re.compile(r"np\.(float|int|uint|bool|complex|str)\w*\(|array\(|dtype=")


def fuzz_settings(examples):
    """settings() of a fuzz test with ``examples`` examples in CI (CMMS_FUZZ_EXAMPLES overrides)."""
    count = int(_SCALE) if _SCALE else examples
    return settings(derandomize=not _RANDOM, max_examples=count, deadline=None, database=None,
                    suppress_health_check=list(HealthCheck), print_blob=True)


class Hang(Exception):
    """An example ran longer than the watchdog allows."""


class watchdog:
    """Raise Hang in the main thread if the block runs longer than ``seconds``."""

    def __init__(self, seconds=_TIMEOUT):
        self.seconds = seconds

    def __enter__(self):
        self.active = threading.current_thread() is threading.main_thread() and hasattr(signal, "SIGALRM")
        if self.active:
            def fire(signum, frame):
                raise Hang(f"no answer within {self.seconds} s")
            self.previous = signal.signal(signal.SIGALRM, fire)
            signal.setitimer(signal.ITIMER_REAL, self.seconds)
        return self

    def __exit__(self, *exc):
        if self.active:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self.previous)
        return False


#: Outcome counts per test (printed by test_report_outcomes with -s; written in survey mode).
OUTCOMES = {}
_SURVEY = os.environ.get("CMMS_FUZZ_SURVEY")
DEFECTS = {}


def _write_survey():
    with open(_SURVEY, "w") as stream:
        json.dump({"outcomes": OUTCOMES, "defects": DEFECTS}, stream, indent=1, default=str)


if _SURVEY:
    atexit.register(_write_survey)


def survey(test):
    """In survey mode, a defect of ``test``'s body is recorded (class: exception type and the
    innermost frame in cmms_drake) and the example passes; otherwise the body runs as is."""
    def decorate(body):
        if not _SURVEY:
            return body

        def wrapped(*args, **kwargs):
            try:
                body(*args, **kwargs)
            except (KeyboardInterrupt, UnsatisfiedAssumption):
                raise
            except BaseException as error:  # noqa: B036 -- SystemExit from Drake is a defect too
                frames = traceback.extract_tb(error.__traceback__)
                inside = [f for f in frames if "/cmms_drake/" in f.filename] or frames
                where = f"{os.path.basename(inside[-1].filename)}:{inside[-1].lineno}"
                first = str(error).splitlines()[0][:200] if str(error) else ""
                kind = "assert" if isinstance(error, AssertionError) else type(error).__name__
                key = f"{kind} @ {where}" + (f" :: {first[:60]}" if kind == "assert" else "")
                _count(test, "defect")
                entry = DEFECTS.setdefault(key, {"count": 0, "tests": [], "message": first,
                                                 "example": repr((args, kwargs))[:1500],
                                                 "traceback": "".join(traceback.format_tb(error.__traceback__)[-4:])})
                entry["count"] += 1
                if test not in entry["tests"]:
                    entry["tests"].append(test)
        wrapped.__name__, wrapped.__doc__ = body.__name__, body.__doc__
        import inspect
        wrapped.__signature__ = inspect.signature(body)
        return wrapped
    return decorate


def _count(test, outcome):
    OUTCOMES.setdefault(test, {}).setdefault(outcome, 0)
    OUTCOMES[test][outcome] += 1


def check_error(error):
    """The package's error: a ValueError subclass with a plain, non-empty message."""
    assert isinstance(error, CmmsError) and isinstance(error, ValueError)
    message = str(error)
    assert message.strip(), f"{type(error).__name__} with an empty message"
    assert not NUMPY_REPR.search(message), f"numpy repr in the message: {message!r}"


def outcome_of(test, call):
    """Run ``call`` under the watchdog: its result, or None after the package's error (checked)."""
    try:
        with watchdog():
            result = call()
    except CmmsError as error:
        check_error(error)
        _count(test, f"CmmsError:{type(error).__name__}")
        return None
    return result


def check_sound_plan(result, tolerance=1e-2):
    """A returned plan keeps the promise: finite, within its limits, continuous joint paths."""
    assert isinstance(result, cmms_drake.Plan), type(result)
    T = result.traversal_time
    assert np.isfinite(T) and T > 0.0, f"traversal_time {T}"
    for name in ("sdot", "sddot", "gridpoints", "times"):
        values = np.asarray(getattr(result, name), dtype=float)
        assert np.all(np.isfinite(values)), f"plan.{name} has NaN/inf: {values}"
    assert np.all(result.sdot >= 0.0)
    assert np.all(np.diff(result.times) >= 0.0), "stage times decrease"
    # Dense samples in time (and the trajectories' own knots).
    knots, _, _ = result.torque_samples
    dense = np.unique(np.concatenate([np.linspace(0.0, T, 20 * result.gridpoints.size + 1), knots]))
    for name in ("positions", "velocities", "torques", "wrenches"):
        trajectory = getattr(result, name)
        values = np.array([trajectory.value(t).ravel() for t in dense])
        assert np.all(np.isfinite(values)), f"plan.{name} has NaN/inf at t = {dense[~np.isfinite(values).all(1)][0]}"
    s = result.path_parameter(dense)
    assert np.all(np.isfinite(s)) and np.all(np.diff(s) >= -1e-9), "s(t) is not monotone"
    # Continuity: between consecutive knots the joint positions move no more than the planned
    # joint velocities at both ends explain (a branch flip of the inverse kinematics, or a jump
    # of the angles by 2 pi, would show here).
    q = np.array([result.positions.value(t).ravel() for t in knots])
    v = np.array([result.velocities.value(t).ravel() for t in knots])
    dt = np.diff(knots)[:, None]
    step = np.abs(np.diff(q, axis=0))
    allowed = 2.0 * dt * np.maximum(np.abs(v[:-1]), np.abs(v[1:])) + 1e-6
    bad = np.argwhere(step > allowed)
    assert not bad.size, (f"joint {bad[0][1]} steps {step[tuple(bad[0])]:.6g} rad between t = "
                          f"{knots[bad[0][0]]:.6g} and {knots[bad[0][0] + 1]:.6g} s; its planned "
                          f"velocities explain {allowed[tuple(bad[0])]:.6g}")
    if tolerance is not None:
        check = check_plan(result, 10)
        limit = 1.0 + max(tolerance, WRENCH_INTERPOLATION)
        for kind in ("torque_ratio", "velocity_ratio", "acceleration_ratio"):
            ratio = getattr(check, kind)
            assert np.isfinite(ratio) and ratio <= limit, (kind, ratio, check.worst_joint, check.worst_s)


def run_plan(test, scenario, method="lpp", integrator="reachability", num_gridpoints=20, **options):
    """plan() under the promise: the package's error (checked) or a sound plan; the outcome counted."""
    result = outcome_of(test, lambda: _planner(scenario, method, integrator, num_gridpoints, **options))
    if result is not None:
        # plan() accepted the tolerance; None skips its check, and so the limits (not the rest).
        check_sound_plan(result, options.get("torque_tolerance", 1e-2))
        _count(test, "plan within limits")
    return result


# ----------------------------------------------------------------------------- strategies

EXTREME_NUMBERS = [math.nan, math.inf, -math.inf, 1e12, -1e12, 1e20, 1e200, 1e-300, -1e-300, 0.0, -0.0,
                   -1.0, 5e-324, np.float64(1e20), np.float32(2.5), np.int64(3)]
JUNK = [True, False, None, "1.0", "rigid", b"1", [], (), {}, object(), 1 + 2j, np.bool_(True)]


def extreme_scalar():
    return st.sampled_from(EXTREME_NUMBERS + JUNK)


def number(low, high):
    """A plausible number in [low, high], sometimes an extreme one or junk."""
    return st.one_of(st.floats(low, high, allow_nan=False, allow_infinity=False),
                     st.floats(low, high, allow_nan=False, allow_infinity=False),
                     st.integers(int(math.ceil(low)), int(math.floor(high))) if high - low >= 1 else st.nothing(),
                     extreme_scalar())


def vector(center, spread, shape):
    """An array near ``center`` (shape ``shape``) as nested tuples/lists/arrays; sometimes an
    entry is extreme, or the shape is wrong."""
    center = np.asarray(center, dtype=float)

    def build(parts):
        noise, container, entry, poke, wrong = parts
        value = center + spread * np.array(noise).reshape(shape)
        value = value.astype(object)
        if poke:
            value.flat[poke[0] % value.size] = entry
        if wrong == "flat":
            value = value.ravel()
        elif wrong == "short":
            value = value.ravel()[:-1]
        elif wrong == "long":
            value = np.append(value.ravel(), 1.0).astype(object)
        elif wrong == "transposed":
            value = value.T if value.ndim == 2 else value.reshape(-1, 1)
        elif wrong == "scalar":
            value = float(center.ravel()[0])
        elif wrong == "ragged" and np.ndim(value) == 2:
            return (tuple(value[0]), tuple(value[1][:-1]))
        if isinstance(value, float):
            return value
        if container == "array":
            try:
                return np.array(value.tolist(), dtype=float)
            except (TypeError, ValueError):
                return value.tolist()
        if container == "list":
            return value.tolist()
        return _tuples(value.tolist())

    size = int(np.prod(shape))
    return st.tuples(
        st.lists(st.floats(-1.0, 1.0), min_size=size, max_size=size),
        st.sampled_from(["tuple", "list", "array"]),
        extreme_scalar(),
        st.one_of(st.just(()), st.tuples(st.integers(0, 7))),
        st.sampled_from([None] * 8 + ["flat", "short", "long", "transposed", "scalar", "ragged"]),
    ).map(build)


def _tuples(value):
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def positive_table(low, high):
    """A (2, 3) table of limits in [low, high] (sometimes a junk entry or shape)."""
    mid, half = 0.5 * (low + high), 0.5 * (high - low)
    return vector(np.full((2, 3), mid), half, (2, 3))


OVERRIDES = {
    "torque_limits": positive_table(5.0, 400.0),
    "object_mass": number(0.01, 40.0),
    "object_thickness": number(0.001, 0.5),
    "grasp_separation": number(0.02, 0.8),
    "path_start": vector((0.35, 1.0), 0.25, (2,)),
    "path_end": vector((0.65, 1.4), 0.25, (2,)),
    "base_positions": vector(((0.0, 0.0), (0.7, 0.0)), 0.2, (2, 2)),
    "tip_angles": vector((0.0, math.pi), 0.4, (2,)),
    "elbow_signs": st.sampled_from([(1, 1), (1, -1), (-1, 1), (-1, -1), (0, 1), (2, 1), (1.0, 1.0),
                                    (True, True), ("1", 1), (1,), (1, 1, 1), 1, None, (np.int64(1), -1),
                                    (math.nan, 1), [1, -1], np.array([1, 1])]),
    "internal_force_limits": st.one_of(st.none(), vector((10.0, 10.0), 10.0, (2,)),
                                       st.tuples(number(0.0, 100.0), number(0.0, 100.0))),
    "internal_forces": vector((0.0, 0.0, 0.0), 20.0, (3,)),
    "contact": st.sampled_from(["rigid", "soft", "Rigid", "", None, 1, ("rigid",), "point"]),
    "velocity_limits": st.one_of(st.none(), positive_table(0.2, 30.0)),
    "acceleration_limits": st.one_of(st.none(), positive_table(1.0, 300.0)),
}

METHOD_CALLS = st.sampled_from([("lpp", "reachability", {}), ("old", "reachability", {}),
                                ("fixed", "reachability", {"alpha": 0.5}), ("lpp", "switching", {}),
                                ("old", "switching", {}), ("fixed", "reachability", {"alpha": 0.3})])


# ----------------------------------------------------------------------------- scenarios

@fuzz_settings(150)
# Regression examples (each a defect class found by this suite), then the random ones.
@example(case="5.1", overrides={"acceleration_limits": ((1e-300,) * 3,) * 2},
         call=("fixed", "reachability", {"alpha": 0.5}), num_gridpoints=15)
@example(case="5.1", overrides={"base_positions": ((0.0, 0.0), (0.7,))}, call=("lpp", "reachability", {}),
         num_gridpoints=10)
@example(case="5.1", overrides={"elbow_signs": 1}, call=("lpp", "reachability", {}), num_gridpoints=10)
@given(case=st.sampled_from(["5.1", "5.2", "5.3"]),
       overrides=st.dictionaries(st.sampled_from(sorted(OVERRIDES)), st.none(), min_size=1, max_size=3).flatmap(
           lambda keys: st.fixed_dictionaries({k: OVERRIDES[k] for k in keys})),
       call=METHOD_CALLS, num_gridpoints=st.integers(10, 25))
@survey('scenario')
def test_scenario_overrides(case, overrides, call, num_gridpoints):
    """paper_scenario with overrides of every field: the package's error, or a sound plan."""
    scenario = outcome_of("scenario", lambda: paper_scenario(case, **overrides))
    if scenario is None:
        return
    assert isinstance(scenario, cmms_drake.Scenario)
    hash(scenario)  # immutable: the planner caches by it
    method, integrator, options = call
    run_plan("scenario", scenario, method, integrator, num_gridpoints, **options)
    bounds = outcome_of("scenario bounds", lambda: _acceleration_bounds(scenario, 0.5, 1.0, method, **options))
    if bounds is not None:
        assert np.isfinite(bounds.sddot_min) and np.isfinite(bounds.sddot_max), bounds
        assert bounds.sddot_min <= bounds.sddot_max, bounds


@fuzz_settings(60)
@given(field=st.sampled_from(sorted(OVERRIDES)), value=extreme_scalar())
@survey('scenario junk')
def test_scenario_junk_values(field, value):
    """Any junk or extreme scalar for any field is the package's error or a valid scenario."""
    scenario = outcome_of("scenario junk", lambda: paper_scenario("5.1", **{field: value}))
    if scenario is not None:
        _count("scenario junk", "scenario accepted")
        hash(scenario)


# ----------------------------------------------------------------------------- custom paths

class PolynomialPath(ObjectPath):
    """p(s) = sum_k a_k s^k (planar), theta(s) = sum_k b_k s^k, exact derivatives."""

    def __init__(self, a, b):
        self.a = np.asarray(a, dtype=float)  # (d + 1, 2)
        self.b = np.asarray(b, dtype=float)  # (e + 1,)

    def evaluate_many(self, s):
        s = np.asarray(s, dtype=float)
        pa, pb = np.polynomial.polynomial, np.polynomial.polynomial
        da, dda = [pa.polyder(self.a, m, axis=0) for m in (1, 2)]
        db, ddb = [pb.polyder(self.b, m) for m in (1, 2)]
        value = lambda c: np.stack([pa.polyval(s, c[:, 0]), pa.polyval(s, c[:, 1])], axis=1)
        return PathPoint(value(self.a), value(da), value(dda), pb.polyval(s, self.b), pb.polyval(s, db),
                         pb.polyval(s, ddb))

    def __repr__(self):
        return f"PolynomialPath({self.a.tolist()}, {self.b.tolist()})"


class ArcPath(ObjectPath):
    """A circular arc about ``center`` of ``radius`` from angle phi0 to phi1; theta = omega s."""

    def __init__(self, center, radius, phi0, phi1, omega):
        self.center, self.radius = np.asarray(center, dtype=float), float(radius)
        self.phi0, self.phi1, self.omega = float(phi0), float(phi1), float(omega)

    def evaluate_many(self, s):
        s = np.asarray(s, dtype=float)
        w = self.phi1 - self.phi0
        phi = self.phi0 + w * s
        u = np.stack([np.cos(phi), np.sin(phi)], axis=1)
        n = np.stack([-np.sin(phi), np.cos(phi)], axis=1)
        m = s.size
        return PathPoint(self.center + self.radius * u, self.radius * w * n, -self.radius * w * w * u,
                         self.omega * s, np.full(m, self.omega), np.zeros(m))

    def __repr__(self):
        return f"ArcPath({self.center.tolist()}, {self.radius}, {self.phi0}, {self.phi1}, {self.omega})"


class BrokenPath(ObjectPath):
    """A smooth path that breaks in one way: NaN, wrong shapes, wrong types, or an exception."""

    def __init__(self, base, how, where):
        self.base, self.how, self.where = base, how, where

    def evaluate_many(self, s):
        point = self.base.evaluate_many(s)
        how = self.how
        parts = list(point)
        k = self.where % 6
        m = np.asarray(s).size
        if how.startswith("raise:"):
            raise {"ValueError": ValueError, "IndexError": IndexError, "ZeroDivisionError": ZeroDivisionError,
                   "RuntimeError": RuntimeError, "SystemExit": SystemExit, "TypeError": TypeError,
                   "CmmsError": CmmsError}[how[6:]]("broken path")
        if how == "nan":
            parts[k] = np.array(parts[k], dtype=float)
            parts[k].flat[m // 2] = np.nan
        elif how == "inf":
            parts[k] = np.array(parts[k], dtype=float)
            parts[k].flat[0] = np.inf
        elif how == "huge":
            parts[k] = np.array(parts[k], dtype=float) * 1e200
        elif how == "transposed":
            parts[k] = np.asarray(parts[k]).T if np.ndim(parts[k]) == 2 else np.asarray(parts[k])[:, None]
        elif how == "short":
            parts[k] = np.asarray(parts[k])[:-1]
        elif how == "scalar":
            parts[k] = 0.0
        elif how == "strings":
            parts[k] = np.asarray(parts[k]).astype(str)
        elif how == "none":
            parts[k] = None
        elif how == "complex":
            parts[k] = np.asarray(parts[k]) + 1j
        elif how == "objects":
            parts[k] = [object()] * m
        elif how == "five":
            return tuple(parts[:5])
        elif how == "list":
            return list(parts)
        elif how == "dict":
            return dict(zip(PathPoint._fields, parts))
        elif how == "returns None":
            return None
        elif how == "single row":
            return PathPoint(*(np.asarray(part)[:1] for part in parts))
        return PathPoint(*parts)

    def __repr__(self):
        return f"BrokenPath({self.base!r}, {self.how!r}, {self.where})"


REACH = 2.0  # links 1 + 1 m to the wrist; link 3 is 0.1 m


@st.composite
def polynomial_paths(draw):
    """Low-order polynomials near the paper's path (0.35, 1.0) -> (0.65, 1.4), small rotations."""
    start = np.array([0.35, 1.0]) + draw(st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1)))
    end = np.array([0.65, 1.4]) + draw(st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1)))
    degree = draw(st.integers(1, 3))
    a = np.zeros((degree + 1, 2))
    a[0] = start
    bends = np.array([draw(st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))) for _ in range(degree - 1)])
    if degree > 1:
        a[2:] = bends
    a[1] = end - start - a[2:].sum(axis=0)
    b = np.array([draw(st.floats(-0.3, 0.3)) for _ in range(draw(st.integers(1, 3)))])
    return PolynomialPath(a, b)


@st.composite
def arc_paths(draw):
    """Arcs through the paper's workspace, bulging either way, with a small rotation."""
    center = np.array([0.5, 1.2]) + draw(st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1)))
    radius = draw(st.floats(0.05, 0.3))
    phi0 = draw(st.floats(-math.pi, math.pi))
    sweep = draw(st.floats(-2.0, 2.0).filter(lambda w: abs(w) > 0.05))
    return ArcPath(center, radius, phi0, phi0 + sweep, draw(st.floats(-0.3, 0.3)))


@st.composite
def singular_paths(draw):
    """Straight lines to (and past) a singular configuration: arm 1 stretched (|wrist| = 2 m)
    or folded, or through the other arm's base; or a path that does not move at all."""
    kind = draw(st.sampled_from(["stretched", "past reach", "folded", "stationary", "tangent"]))
    if kind == "stationary":
        point = np.array([0.5, 1.2])
        return PolynomialPath(np.array([point, [0.0, 0.0]]), np.array([0.0]))
    if kind == "tangent":
        # The path's speed vanishes at s = 0.5 (p' = 0 there): a cusp of the parametrization.
        c = np.array([0.15, 0.2])
        a = np.array([[0.35, 1.0], [0.0, 0.0], [3 * c[0] * 0.5, 3 * c[1] * 0.5], [0.0, 0.0]])
        # p(s) = p0 + c ((s - 0.5)^3 + 0.125) expanded: c (s^3 - 1.5 s^2 + 0.75 s)
        a = np.array([[0.35, 1.0], 0.75 * c, -1.5 * c, c])
        return PolynomialPath(a, np.array([0.0]))
    # arm 1 at (0, 0) holds the bar's left end with link 3 along +x: wrist = p - (0.2, 0).
    fraction = {"stretched": draw(st.floats(0.995, 1.0)), "past reach": draw(st.floats(1.0, 1.05)),
                "folded": draw(st.floats(0.0, 0.02))}[kind]
    direction = draw(st.floats(0.3, 1.3))
    target_wrist = fraction * REACH * np.array([math.cos(direction), math.sin(direction)])
    end = target_wrist + np.array([0.2, 0.0])
    start = np.array([0.35, 1.0])
    if np.allclose(start, end):
        end = end + 0.01
    return PolynomialPath(np.array([start, end - start]), np.array([0.0]))


@st.composite
def broken_paths(draw):
    base = draw(st.one_of(polynomial_paths(), arc_paths()))
    how = draw(st.sampled_from(["nan", "inf", "huge", "transposed", "short", "scalar", "strings", "none", "complex",
                                "objects", "five", "list", "dict", "returns None", "single row",
                                "raise:ValueError", "raise:IndexError", "raise:ZeroDivisionError",
                                "raise:RuntimeError", "raise:SystemExit", "raise:TypeError", "raise:CmmsError"]))
    return BrokenPath(base, how, draw(st.integers(0, 5)))


@fuzz_settings(110)
@example(path=PolynomialPath([[0.35, 1.0], [0.40893907964384507, 0.5597150189429407], [0.139250836197218, 0.0],
                              [-0.24818991584106126, -0.22922360788943472]], [0.001, 0.0, 0.15947305122296368]),
         call=("lpp", "reachability", {}), case="5.2", num_gridpoints=12)
@given(path=st.one_of(polynomial_paths(), arc_paths(), singular_paths(), broken_paths()),
       call=METHOD_CALLS, case=st.sampled_from(["5.1", "5.2"]), num_gridpoints=st.integers(10, 25))
@survey('paths')
def test_custom_paths(path, call, case, num_gridpoints):
    """A user's planar path, smooth, singular or broken: the package's error, or a sound plan."""
    method, integrator, options = call
    run_plan("paths", paper_scenario(case), method, integrator, num_gridpoints, path=path, **options)


# ----------------------------------------------------------------------------- plan() arguments

ANY_VALUE = st.one_of(st.sampled_from(EXTREME_NUMBERS + JUNK), st.floats(-2.0, 3.0), st.integers(-3, 50))
SPEEDS = st.one_of(st.sampled_from(EXTREME_NUMBERS + JUNK), st.floats(0.0, 10.0), st.floats(-1.0, 0.0))


VALID_PLAN_ARGUMENTS = {
    "method": st.sampled_from(["lpp", "old", "fixed"]),
    "integrator": st.sampled_from(["reachability", "switching"]),
    "num_gridpoints": st.integers(10, 40),
    "alpha": st.floats(0.0, 1.0),
    "sdot_start": st.one_of(st.just(0.0), st.floats(0.0, 4.0)),
    "sdot_end": st.one_of(st.just(0.0), st.floats(0.0, 4.0)),
    "discretization": st.sampled_from(["collocation", "interpolation"]),
    "torque_tolerance": st.one_of(st.none(), st.floats(0.0, 0.2), st.just(0.0)),
    "max_refinements": st.integers(0, 4),
}
JUNK_PLAN_ARGUMENTS = {
    "method": st.sampled_from(["LPP", "", None, 1, "toppra"]),
    "integrator": st.sampled_from(["toppra", None, "", 0]),
    "num_gridpoints": st.sampled_from([0, 1, 2, 3, -5, 10.0, True, "20", None, np.int64(12), math.nan, 2**70, 10**12]),
    "alpha": st.one_of(st.floats(-0.5, 1.5), ANY_VALUE, st.tuples(st.floats(0, 1), st.floats(0, 1)),
                       st.just((0.5, 0.5)), st.just([0.2, 0.3, 0.5]), st.just(np.array([0.5, 0.5]))),
    "sdot_start": SPEEDS, "sdot_end": SPEEDS,
    "discretization": st.sampled_from(["spline", None, 3, "Collocation"]),
    "torque_tolerance": st.sampled_from(EXTREME_NUMBERS + JUNK + [-0.01]),
    "max_refinements": st.sampled_from([-1, 2.0, True, None, "3", np.int64(2), math.inf]),
}


@st.composite
def plan_arguments(draw):
    """Valid plan() arguments in random combinations; half the time one of them is junk."""
    chosen = {name: draw(strategy) for name, strategy in VALID_PLAN_ARGUMENTS.items()
              if name in ("method", "integrator", "num_gridpoints") or draw(st.booleans())}
    if chosen["method"] == "fixed":
        chosen.setdefault("alpha", draw(VALID_PLAN_ARGUMENTS["alpha"]))
    elif chosen["method"] == "old":
        chosen.pop("alpha", None)
    if chosen["integrator"] == "switching":
        chosen.pop("discretization", None)
    if draw(st.booleans()):
        name = draw(st.sampled_from(sorted(JUNK_PLAN_ARGUMENTS)))
        chosen[name] = draw(JUNK_PLAN_ARGUMENTS[name])
    return chosen


@fuzz_settings(120)
@example(arguments={"method": "lpp", "integrator": "reachability", "num_gridpoints": 2**70}, case="5.1")
@example(arguments={"method": "lpp", "integrator": "reachability", "num_gridpoints": 10**12}, case="5.1")
@given(arguments=plan_arguments(), case=st.sampled_from(["5.1", "5.2", "5.3"]))
@survey('plan args')
def test_plan_arguments(arguments, case):
    """plan()'s arguments of every type: the package's error, or a sound plan."""
    options = dict(arguments)
    method, integrator, num_gridpoints = (options.pop(k) for k in ("method", "integrator", "num_gridpoints"))
    run_plan("plan args", paper_scenario(case), method, integrator, num_gridpoints, **options)


# ----------------------------------------------------------------------------- acceleration_bounds

BOUND_VALUES = st.one_of(st.floats(0.0, 1.0), st.floats(-1.0, 2.0), st.floats(0.0, 30.0),
                         st.sampled_from(EXTREME_NUMBERS + JUNK + [1e200, -1e200, np.float64(0.5), np.array(0.5),
                                                                   np.array([0.5]), [0.5], "0.5"]))


@fuzz_settings(200)
@example(s=np.int64(3), sdot=1.0, method="lpp", alpha=None, case="5.1")
@example(s=0.5, sdot=np.float64(-1.0), method="lpp", alpha=None, case="5.1")
@example(s=0.5, sdot=1.0, method="fixed", alpha=np.float64(2.0), case="5.1")
@given(s=BOUND_VALUES, sdot=BOUND_VALUES, method=st.sampled_from(["lpp", "old", "fixed", "bogus"]),
       alpha=st.one_of(st.none(), st.floats(0.0, 1.0), ANY_VALUE, st.just((0.4, 0.6))),
       case=st.sampled_from(["5.1", "5.2", "5.3"]))
@survey('bounds')
def test_acceleration_bounds(s, sdot, method, alpha, case):
    """acceleration_bounds at any (s, sdot): the package's error or finite, ordered bounds."""
    scenario = paper_scenario(case)
    options = {} if alpha is None else {"alpha": alpha}
    result = outcome_of("bounds", lambda: _acceleration_bounds(scenario, s, sdot, method, **options))
    if result is None:
        return
    assert isinstance(result, cmms_drake.AccelerationBounds)
    lo, hi = result.sddot_min, result.sddot_max
    assert isinstance(lo, float) and isinstance(hi, float), (type(lo), type(hi))
    assert np.isfinite(lo) and np.isfinite(hi) and lo <= hi, (lo, hi)
    for a in (result.alpha_min, result.alpha_max):
        assert a is None or np.all(np.isfinite(a)), a
    _count("bounds", "finite bounds")


# ----------------------------------------------------------------------------- simulate

@pytest.fixture(scope="module")
def small_plan():
    return _planner(paper_scenario("5.1"), "lpp", "reachability", 10)


@fuzz_settings(50)
@example(options={"html_path": ""}, target="plan")
@example(options={"pd": "yes"}, target="plan")
@given(options=st.fixed_dictionaries({}, optional={
    "hold": st.sampled_from(EXTREME_NUMBERS + JUNK + [-0.1]),
    "time_step": st.sampled_from(EXTREME_NUMBERS + JUNK + [1.0, 10.0]),
    "kp": st.sampled_from(EXTREME_NUMBERS + JUNK), "kd": st.sampled_from(EXTREME_NUMBERS + JUNK),
    "pd": st.sampled_from([None, "yes", 2, np.array([True, False])]),
    "html_path": st.sampled_from([3, b"", "/nonexistent/dir/x.html", "/tmp", object(), "", True]),
    "bogus": st.just(1)}).filter(bool),
    target=st.sampled_from(["plan", "plan", "plan", None, "scenario", 3]))
@survey('simulate')
def test_simulate_rejects_bad_options(small_plan, options, target):
    """simulate with an invalid option (or not a plan) is the package's error, before simulating."""
    plan = {"plan": small_plan, "scenario": paper_scenario("5.1"), None: None, 3: 3}[target]
    valid = {"hold": lambda v: _plain(v) and 0 <= v < math.inf,
             "time_step": lambda v: _plain(v) and 0 < v <= 0.1 * small_plan.traversal_time,
             "kp": lambda v: _plain(v) and 0 <= v < math.inf, "kd": lambda v: _plain(v) and 0 <= v < math.inf}
    # Keep only examples that are invalid somewhere (a valid simulation is slow: see the next test).
    assume(target != "plan" or any(not valid.get(k, lambda v: False)(v) for k, v in options.items()))
    result = outcome_of("simulate", lambda: _simulate(plan, **options))
    assert result is None, f"simulate accepted {options} for {target!r}"


@fuzz_settings(30)
@example(resolution=np.float32(2.5))
@given(resolution=st.one_of(st.integers(-2, 30), st.sampled_from(EXTREME_NUMBERS + JUNK + [10**9])))
@survey("check_plan")
def test_check_plan_resolution(small_plan, resolution):
    """check_plan's resolution of every type: the package's error, or finite ratios."""
    assume(resolution != 10**9)  # a valid but huge resolution is slow by design
    check = outcome_of("check_plan", lambda: check_plan(small_plan, resolution))
    if check is not None:
        assert np.isfinite(check.torque_ratio) and check.torque_ratio <= 1.0 + 0.01, check
        _count("check_plan", "checked")


def _plain(value):
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)) \
        and not (isinstance(value, float) and math.isnan(value))


@pytest.mark.parametrize("options", [{"hold": 0.0}, {"hold": 0.05, "time_step": 2e-3, "pd": False}])
def test_simulate_valid(small_plan, options):
    """At most two valid simulations: the object follows the plan, nothing is NaN."""
    with watchdog():
        result = _simulate(small_plan, **options)
    assert np.all(np.isfinite(result.object_positions)) and np.all(np.isfinite(result.torques))
    assert np.isfinite(result.max_tracking_error) and result.max_tracking_error < 0.05, result.max_tracking_error
    _count("simulate", "simulated")


@pytest.mark.parametrize("hold", [1e6, 1e20])
def test_simulate_huge_hold(small_plan, hold):
    """A finite but huge hold must not hang: the package's error, or an answer within the watchdog."""
    with watchdog(20.0):
        try:
            result = _simulate(small_plan, hold=hold)
        except CmmsError as error:
            check_error(error)
            return
    assert np.all(np.isfinite(result.object_positions))


def test_report_outcomes():
    """Print the outcome counts of the fuzz tests above (run with -s to see them)."""
    for test, counts in OUTCOMES.items():
        print(f"\n{test}: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
