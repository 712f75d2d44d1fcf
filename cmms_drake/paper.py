"""The paper's Section 5 table beside ours (``paper_table``, ``format_table``), and the same
table for any system (``system_plans``).

The paper's numbers (Moon and Ahmad, Sec. 5) come from its lost Figure 4
scenario on a Gould NP1; ours come from the reconstructed reference scenario
(the README's "reference scenario"), so traversal times differ while their relations hold.
"""

from typing import NamedTuple, Optional

import numpy as np

from cmms_drake.bounds import CmmsProblem
from cmms_drake.errors import CmmsError
from cmms_drake.planning import plan
from cmms_drake.scenario import paper_scenario
from cmms_drake.system import as_system

#: What the paper reports per case: (method, traversal time s, switching s, steps, computing time s).
PAPER_RESULTS = {
    "5.1": [("lpp", 0.339, 0.60, 108, 5.78), ("old", 0.339, 0.60, 79, 0.80)],
    "5.2": [("lpp", 0.316, 0.63, None, 6.46)],
    "5.3": [("old", 0.393, 0.65, None, 0.64)],
}


class TableRow(NamedTuple):
    """One row of the table: a case (or system), a method and integrator, the paper's values and ours.

    Where planning failed, ``traversal_time``, ``steps`` and ``compute_time`` are None,
    ``switching_points`` is empty and ``error`` says why ("<error type>: <message>").
    """

    case: str
    method: str
    integrator: str
    paper_time: Optional[float]
    paper_switch: Optional[float]
    paper_steps: Optional[int]
    paper_compute: Optional[float]
    traversal_time: Optional[float]
    switching_points: tuple
    steps: Optional[int]
    compute_time: Optional[float]
    error: Optional[str] = None


#: Rows beyond the paper's: unbounded LPP (5.2 only bounds it) and the equal split.
BASELINES = (("lpp", None), ("fixed", 0.5))



def column_notes(paper=True):
    """What the table's columns mean (``format_table(rows, footer=True)`` prints it under the table)."""
    both = (lambda theirs, ours: f"{theirs}, {ours}") if paper else (lambda theirs, ours: ours)
    return (
        f"{both('paper ms', 'ours ms')}: traversal time of the path (ms).",
        f"{both('paper sw', 'ours sw')}: switching points, the path parameter s in [0, 1] where the "
        "profile turns from accelerating to braking.",
        f"{both('p.steps', 'steps')}: phase-plane steps (" + ("the paper's; ours: " if paper else "")
        + "stages for reachability, Heun steps for switching).",
        f"{both('p.cpu s', 'cpu s')}: computing time (s" + ("; the paper's on a Gould NP1, ours" if paper else "")
        + " on this machine, with the torque check between gridpoints and its refinements).",
    )


#: The CSV header of :func:`csv_rows`: every quantity with its unit, in the screen table's order.
CSV_HEADER = ("case", "method", "integrator", "paper traversal time (ms)", "traversal time (ms)",
              "paper switching point (path parameter s)", "switching points (path parameter s)",
              "paper steps", "steps", "paper compute time (s)", "compute time (s)", "error")


def table_methods(case):
    """(method, alpha) rows of a case: LPP, OLD, the equal split, and unbounded LPP for 5.2."""
    methods = [("lpp", None), ("old", None), ("fixed", 0.5)]
    return methods + [("lpp-unbounded", None)] if case == "5.2" else methods


def system_methods(system):
    """(method, alpha) rows of any system: LPP, OLD (over the simplex for K > 2) and the equal split."""
    K = as_system(system).num_arms
    return [("lpp", None), ("old", None), ("fixed", 0.5 if K == 2 else (1.0 / K,) * K)]


def method_label(method, alpha=None):
    """A row's method: "lpp", "old", "lpp-unbounded", "fixed a=0.5" (arm 1's share),
    "fixed equal" (K equal shares) or "fixed a=0.5/0.25/0.25"."""
    if alpha is None:
        return method
    shares = np.atleast_1d(np.asarray(alpha, dtype=float))
    if shares.size == 1:
        return f"fixed a={float(shares[0]):g}"
    if np.allclose(shares, shares[0]):
        return "fixed equal"
    return "fixed a=" + "/".join(f"{float(a):g}" for a in shares)


def system_plans(system, methods=None, num_gridpoints=100, integrators=("reachability", "switching"),
                 keep_errors=False, progress=None, **options):
    """The plans of ``system`` for each (method, alpha) of ``methods`` (default
    :func:`system_methods`) and each integrator: a dict (method label, integrator) -> Plan.

    Args:
        keep_errors: if True, a plan that fails with the package's error (:class:`CmmsError`:
            infeasible, too coarse a grid, switching curves that do not meet) leaves that
            error as its value instead of raising, and the others are still planned.
        progress: called with (label, integrator) after each plan (or error).
        options: passed to :func:`~cmms_drake.planning.plan` (``torque_tolerance``, ...).
    """
    problem = CmmsProblem(system)
    return _plans(problem, methods or system_methods(system), num_gridpoints, integrators, keep_errors,
                  progress, options)


def _plans(problem, methods, num_gridpoints, integrators, keep_errors, progress, options):
    plans = {}
    for method, alpha in methods:
        target = problem
        if method == "lpp-unbounded":
            target = CmmsProblem(problem.scenario.replace(internal_force_limits=None)
                                 if not hasattr(problem.scenario, "case")
                                 else paper_scenario(problem.scenario.case, internal_force_limits=None))
        label = method_label(method, alpha)
        for integrator in integrators:
            try:
                plans[label, integrator] = plan(target.scenario, method.split("-")[0], integrator, num_gridpoints,
                                                problem=target, **({} if alpha is None else {"alpha": alpha}),
                                                **options)
            except CmmsError as error:
                if not keep_errors:
                    raise
                plans[label, integrator] = error
            if progress is not None:
                progress(label, integrator)
    return plans


def paper_plans(case, num_gridpoints=100, integrators=("reachability", "switching"), methods=None,
                keep_errors=False, progress=None, **options):
    """The plans of one paper case: a dict (method label, integrator) -> Plan.

    Labels: "lpp", "old", "fixed a=0.5" and, for 5.2, "lpp-unbounded" (its LPP without the
    internal-force limits); ``methods`` (a list of (method, alpha)) replaces that list.
    ``keep_errors``, ``progress`` and ``options`` as for :func:`system_plans`.
    """
    if case not in PAPER_RESULTS:
        raise CmmsError(f"unknown paper case {case!r}; expected one of {sorted(PAPER_RESULTS)}")
    return _plans(CmmsProblem(paper_scenario(case)), methods or table_methods(case), num_gridpoints,
                  integrators, keep_errors, progress, options)


def _error_text(error, integrator):
    return f"{type(error).__name__}: {error}"


def table_rows(case, plans, error_text=_error_text):
    """The :class:`TableRow` of each plan of ``case`` (from :func:`paper_plans` or
    :func:`system_plans`; ``case`` names the system for the latter), the paper's beside.

    A value that is an exception (``keep_errors``) gives a failed row whose ``error`` is
    ``error_text(exception, integrator)``.
    """
    reported = {method: values for method, *values in PAPER_RESULTS.get(case, [])}
    rows = []
    for (label, integrator), result in plans.items():
        paper = reported.get(label, (None,) * 4)
        if isinstance(result, Exception):
            rows.append(TableRow(case, label, integrator, *paper, None, (), None, None,
                                 error_text(result, integrator)))
            continue
        rows.append(TableRow(case, label, integrator, *paper, result.traversal_time,
                             tuple(float(v) for v in np.round(result.switching_points, 4)), result.steps,
                             result.compute_time))
    return rows


def paper_table(num_gridpoints=100, cases=("5.1", "5.2", "5.3"), integrators=("reachability", "switching"),
                methods=None):
    """Plan every case of the paper with each method and integrator; a list of :class:`TableRow`.

    Each case runs LPP, OLD, the equal split (alpha = 0.5) and, for 5.2, unbounded LPP;
    ``methods`` (a list of (method, alpha)) replaces that list.
    """
    unknown = sorted(set(cases) - set(PAPER_RESULTS))
    if unknown:
        raise CmmsError(f"unknown paper case(s) {unknown}; expected some of {sorted(PAPER_RESULTS)}")
    return [row for case in cases
            for row in table_rows(case, paper_plans(case, num_gridpoints, integrators, methods))]


def format_switches(points):
    """Switching points as both tables print them: "0.626" or "0.615, 0.870"; "-" if none."""
    return ", ".join(f"{float(s):.3f}" for s in points) or "-"


def format_table(rows, footer=False):
    """The rows as a fixed-width text table (times in ms).

    The paper's columns appear when a row is one of the paper's cases. A failed row shows
    "failed [k]" and its error as note [k] under the table; ``footer`` adds what the columns mean.
    """
    paper = any(r.case in PAPER_RESULTS for r in rows)
    case_width = max([5 if paper else 6] + [len(r.case) for r in rows])
    method_width = max([14] + [len(r.method) for r in rows])
    switch_width = max([14] + [len(format_switches(r.switching_points)) for r in rows])
    fmt = lambda v, f: "-".rjust(int(f.split(".")[0].rstrip("df"))) if v is None else format(v, f)
    columns = [f"{'case' if paper else 'system':<{case_width}}", f"{'method':<{method_width}}", f"{'integrator':<13}"]
    columns += [f"{'paper ms':>8}"] if paper else []
    columns += [f"{'ours ms':>8}"]
    columns += [f"{'paper sw':>8}"] if paper else []
    columns += [f"{'ours sw':>{switch_width}}"]
    columns += [f"{'p.steps':>7}"] if paper else []
    columns += [f"{'steps':>5}"]
    columns += [f"{'p.cpu s':>7}"] if paper else []
    columns += [f"{'cpu s':>7}"]
    header = " ".join(columns)
    lines = [header, "-" * len(header)]
    notes = []
    for r in rows:
        cells = [f"{r.case:<{case_width}}", f"{r.method:<{method_width}}", f"{r.integrator:<13}"]
        if paper:
            cells.append(fmt(r.paper_time and 1e3 * r.paper_time, "8.0f"))
        if r.error is not None:
            notes.append(f"[{len(notes) + 1}] {r.case} {r.method} {r.integrator}: {r.error}")
            ours = (f"{'failed':>8}", f"{f'see [{len(notes)}]':>{switch_width}}", f"{'-':>5}", f"{'-':>7}")
        else:
            ours = (f"{1e3 * r.traversal_time:8.1f}", f"{format_switches(r.switching_points):>{switch_width}}",
                    f"{r.steps:5d}", f"{r.compute_time:7.3f}")
        theirs = (fmt(r.paper_switch, "8.3f"), fmt(r.paper_steps, "7d"), fmt(r.paper_compute, "7.2f"))
        cells.append(ours[0])
        for mine, paper_cell in zip(ours[1:], theirs):
            cells += [paper_cell, mine] if paper else [mine]
        lines.append(" ".join(cells))
    if notes:
        lines += ["", "Failed rows:"] + notes
    if footer:
        lines += [""] + list(column_notes(paper))
    return "\n".join(lines)


def csv_rows(rows):
    """The rows as CSV records under :data:`CSV_HEADER`: times in ms (as on the screen), compute
    times in s, switching points formatted as on the screen (3 decimals, comma-separated), empty cells
    where there is no value (no switching point, a failed plan's numbers, the paper's missing ones)."""
    blank = lambda v, f: "" if v is None else format(v, f)
    records = []
    for r in rows:
        records.append((r.case, r.method, r.integrator, blank(r.paper_time and 1e3 * r.paper_time, ".0f"),
                        blank(r.traversal_time and 1e3 * r.traversal_time, ".4f"),
                        blank(r.paper_switch, ".3f"),
                        ", ".join(f"{float(s):.3f}" for s in r.switching_points),
                        blank(r.paper_steps, "d"), blank(r.steps, "d"), blank(r.paper_compute, ".2f"),
                        blank(r.compute_time, ".4f"), r.error or ""))
    return records
