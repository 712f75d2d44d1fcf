"""Regression: our Section 5 numbers on the reconstructed scenario (computed once, stored here).

They differ from the paper's (its Figure 4 is lost: REFERENCE.md Sec. 1) but keep its relations:
LPP with internal-force bounds (5.2) < OLD with equal robots (5.1) < OLD with a weaker robot 2 (5.3).
Stored from ``paper_table(num_gridpoints=100)`` on 2026-12-13.
"""

import pytest

from cmms_drake.paper import PAPER_RESULTS, format_table, paper_table

STORED = {  # (case, method, integrator): (traversal time s, switching point s)
    ("5.1", "lpp", "reachability"): (0.257138, 0.6263),
    ("5.1", "lpp", "switching"): (0.256748, 0.6265),
    ("5.1", "old", "reachability"): (0.282400, 0.6364),
    ("5.1", "old", "switching"): (0.282249, 0.6342),
    ("5.1", "fixed a=0.5", "reachability"): (0.302908, 0.6364),
    ("5.1", "fixed a=0.5", "switching"): (0.302704, 0.6369),
    ("5.2", "lpp", "reachability"): (0.277051, 0.6263),
    ("5.2", "lpp", "switching"): (0.276925, 0.6321),
    ("5.2", "old", "reachability"): (0.282400, 0.6364),
    ("5.2", "old", "switching"): (0.282249, 0.6342),
    ("5.2", "fixed a=0.5", "reachability"): (0.302908, 0.6364),
    ("5.2", "fixed a=0.5", "switching"): (0.302704, 0.6369),
    ("5.2", "lpp-unbounded", "reachability"): (0.257138, 0.6263),
    ("5.2", "lpp-unbounded", "switching"): (0.256748, 0.6265),
    ("5.3", "lpp", "reachability"): (0.281839, 0.6263),
    ("5.3", "lpp", "switching"): (0.281413, 0.6300),
    ("5.3", "old", "reachability"): (0.318092, 0.5556),
    ("5.3", "old", "switching"): (0.317731, 0.5573),
    ("5.3", "fixed a=0.5", "reachability"): (0.465438, 0.7374),
    ("5.3", "fixed a=0.5", "switching"): (0.464869, 0.7388),
}


@pytest.fixture(scope="module")
def rows():
    return paper_table(num_gridpoints=100)


def test_table_matches_stored_numbers(rows):
    assert {(r.case, r.method, r.integrator) for r in rows} == set(STORED)
    for r in rows:
        time, switch = STORED[(r.case, r.method, r.integrator)]
        assert r.traversal_time == pytest.approx(time, rel=2e-4), (r.case, r.method, r.integrator)
        assert len(r.switching_points) == 1 and r.switching_points[0] == pytest.approx(switch, abs=2e-3)


def test_paper_relations_hold(rows):
    ours = {(r.case, r.method, r.integrator): r.traversal_time for r in rows}
    for integrator in ("reachability", "switching"):
        bounded_lpp, equal_old, weak_old = (ours[("5.2", "lpp", integrator)], ours[("5.1", "old", integrator)],
                                            ours[("5.3", "old", integrator)])
        assert bounded_lpp < equal_old < weak_old
        # The exact LP is never slower than the load split; the equal split is slowest.
        for case in ("5.1", "5.3"):
            assert ours[(case, "lpp", integrator)] <= ours[(case, "old", integrator)] \
                <= ours[(case, "fixed a=0.5", integrator)]


def test_table_prints_the_paper_beside_ours(rows):
    text = format_table(rows)
    assert "339" in text and "393" in text and "316" in text
    assert len(text.splitlines()) == len(rows) + 2
    assert {case for case in PAPER_RESULTS} == {r.case for r in rows}


def test_unknown_case_is_the_package_error():
    from cmms_drake import CmmsError
    with pytest.raises(CmmsError, match="unknown paper case"):
        paper_table(cases=("6.1",))
