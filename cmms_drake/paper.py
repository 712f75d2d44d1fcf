"""The paper's Section 5 table beside ours (``paper_table``, ``format_table``).

The paper's numbers (Moon and Ahmad, Sec. 5) come from its lost Figure 4
scenario on a Gould NP1; ours come from the reconstructed reference scenario
(REFERENCE.md Sec. 2), so traversal times differ while their relations hold.
"""

from typing import NamedTuple, Optional

import numpy as np

from cmms_drake.bounds import CmmsProblem
from cmms_drake.errors import CmmsError
from cmms_drake.planning import plan
from cmms_drake.scenario import paper_scenario

#: What the paper reports per case: (method, traversal time s, switching s, steps, computing time s).
PAPER_RESULTS = {
    "5.1": [("lpp", 0.339, 0.60, 108, 5.78), ("old", 0.339, 0.60, 79, 0.80)],
    "5.2": [("lpp", 0.316, 0.63, None, 6.46)],
    "5.3": [("old", 0.393, 0.65, None, 0.64)],
}


class TableRow(NamedTuple):
    """One row of the table: a case, a method and integrator, the paper's values and ours."""

    case: str
    method: str
    integrator: str
    paper_time: Optional[float]
    paper_switch: Optional[float]
    paper_steps: Optional[int]
    paper_compute: Optional[float]
    traversal_time: float
    switching_points: tuple
    steps: int
    compute_time: float


#: Rows beyond the paper's: unbounded LPP (5.2 only bounds it) and the equal split.
BASELINES = (("lpp", None), ("fixed", 0.5))


def table_methods(case):
    """(method, alpha) rows of a case: LPP, OLD, the equal split, and unbounded LPP for 5.2."""
    methods = [("lpp", None), ("old", None), ("fixed", 0.5)]
    return methods + [("lpp-unbounded", None)] if case == "5.2" else methods


def paper_plans(case, num_gridpoints=100, integrators=("reachability", "switching"), methods=None):
    """The plans of one paper case: a dict (method label, integrator) -> Plan.

    Labels: "lpp", "old", "fixed a=0.5" and, for 5.2, "lpp-unbounded" (its LPP without the
    internal-force limits); ``methods`` (a list of (method, alpha)) replaces that list.
    """
    if case not in PAPER_RESULTS:
        raise CmmsError(f"unknown paper case {case!r}; expected one of {sorted(PAPER_RESULTS)}")
    problem = CmmsProblem(paper_scenario(case))
    plans = {}
    for method, alpha in methods or table_methods(case):
        target = problem
        if method == "lpp-unbounded":
            target = CmmsProblem(paper_scenario(case, internal_force_limits=None))
        label = method if alpha is None else f"fixed a={alpha:g}"
        for integrator in integrators:
            plans[label, integrator] = plan(target.scenario, method.split("-")[0], integrator, num_gridpoints,
                                            problem=target, **({} if alpha is None else {"alpha": alpha}))
    return plans


def table_rows(case, plans):
    """The :class:`TableRow` of each plan of ``case`` (from :func:`paper_plans`), the paper's beside."""
    reported = {method: values for method, *values in PAPER_RESULTS[case]}
    return [TableRow(case, label, integrator, *reported.get(label, (None,) * 4), result.traversal_time,
                     tuple(float(v) for v in np.round(result.switching_points, 4)), result.steps,
                     result.compute_time)
            for (label, integrator), result in plans.items()]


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


def format_table(rows):
    """The rows as a fixed-width text table (times in ms)."""
    header = (f"{'case':<5} {'method':<14} {'integrator':<13} {'paper ms':>8} {'ours ms':>8} "
              f"{'paper sw':>8} {'ours sw':>14} {'p.steps':>7} {'steps':>5} {'p.cpu s':>7} {'cpu s':>7}")
    lines = [header, "-" * len(header)]
    fmt = lambda v, f: "-".rjust(int(f.split(".")[0].rstrip("df"))) if v is None else format(v, f)
    for r in rows:
        switches = ", ".join(f"{s:.3g}" for s in r.switching_points) or "-"
        lines.append(
            f"{r.case:<5} {r.method:<14} {r.integrator:<13} {fmt(r.paper_time and 1e3 * r.paper_time, '8.0f')} "
            f"{1e3 * r.traversal_time:8.1f} {fmt(r.paper_switch, '8.2f')} {switches:>14} "
            f"{fmt(r.paper_steps, '7d')} {r.steps:5d} {fmt(r.paper_compute, '7.2f')} {r.compute_time:7.3f}")
    return "\n".join(lines)
