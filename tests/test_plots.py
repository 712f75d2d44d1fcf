"""The paper's figures on the Agg backend."""

import functools

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import cmms_drake
from cmms_drake import CmmsError, plots
from cmms_drake.planning import maximum_velocity_curve, plan
from conftest import plan_for, problem_for


@functools.lru_cache(maxsize=None)
def three_arm_plan(method="fixed", alpha=(0.5, 0.25, 0.25)):
    return plan(cmms_drake.three_planar_arms(), method, "reachability", 30,
                **({} if alpha is None else {"alpha": alpha}))


@functools.lru_cache(maxsize=None)
def ur5_plan():
    try:
        system = cmms_drake.ur5_pair(velocity_limits=None)
    except cmms_drake.MissingExtraError as error:
        pytest.skip(str(error))
    return plan(system, "lpp", "reachability", 30)


def fits_inside(figure):
    """Whether everything drawn (labels, titles, legends) lies inside the figure: its tight
    bounding box, after drawing on an Agg canvas, within the figure's own box (inches)."""
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    box = figure.get_tightbbox(canvas.get_renderer())
    width, height = figure.get_size_inches()
    return box.x0 >= -1e-6 and box.y0 >= -1e-6 and box.x1 <= width + 1e-6 and box.y1 <= height + 1e-6


def test_phase_plane_overlays_plans_with_mvc_and_switches(tmp_path):
    lpp, old = plan_for("5.2", "lpp"), plan_for("5.2", "old")
    figure = plots.phase_plane([lpp, old])
    assert isinstance(figure, Figure)
    ax = figure.axes[0]
    assert len(ax.lines) == 2 * 2 + 2  # profile and MVC per plan, one switching point each
    np.testing.assert_allclose(ax.lines[0].get_ydata(), lpp.sdot)
    figure.savefig(tmp_path / "phase.png")
    assert (tmp_path / "phase.png").stat().st_size > 10_000


def test_phase_plane_names_case_methods_integrator_and_switching_points():
    lpp, old = plan_for("5.2", "lpp"), plan_for("5.2", "old", "switching")
    figure = plots.phase_plane([lpp, old])
    text = plots.title(figure)
    assert "case 5.2" in text and "LPP" in text and "OLD" in text
    assert "reachability" in text and "switching" in text
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    for result in (lpp, old):
        assert any("switching point" in label and f"{result.switching_points[0]:.3f}" in label for label in labels)


def test_mvc_lies_above_the_profile():
    plan = plan_for("5.1", "old")
    mvc = maximum_velocity_curve(plan)
    assert mvc.shape == plan.sdot.shape and np.all(mvc >= plan.sdot - 1e-9)


def test_other_figures():
    old, lpp = plan_for("5.3", "old"), plan_for("5.2", "lpp")
    alpha = plots.load_distribution(old).axes[0]
    np.testing.assert_allclose(alpha.lines[0].get_ydata()[:-1], old.alpha)
    np.testing.assert_allclose(alpha.lines[0].get_xdata(), old.gridpoints)  # the last stage reaches s = 1
    assert len(plots.joint_torques(lpp).axes) == 6
    forces = plots.end_effector_forces(lpp)
    normal = forces.axes[1].lines[0].get_ydata()
    assert np.abs(normal).max() <= 10.0 * (1 + 1e-6)  # case 5.2 bounds |f_n| by 10 N
    curves = plots.alpha_curves(problem_for("5.1"), 0.4, 3.0)
    labels = [line.get_label() for line in curves.axes[0].lines]
    assert any(label.startswith("alpha* =") for label in labels)
    with pytest.raises(CmmsError, match="OLD or fixed"):
        plots.load_distribution(lpp)
    with pytest.raises(CmmsError, match="at least one plan"):
        plots.phase_plane([])


def test_alpha_curves_are_labelled_by_role():
    old = plan_for("5.1", "old")
    sdot = 0.5 * float(old.sdot.max())  # 3.47... 1/s: not a round number
    figure = plots.alpha_curves(old.problem, 0.4, sdot, old)
    ax = figure.axes[0]
    labels = [line.get_label() for line in ax.lines if not line.get_label().startswith("_")]
    assert any("largest admissible sddot" in label and "the paper's f(alpha)" in label for label in labels)
    assert any("smallest admissible sddot" in label and "the paper's g(alpha)" in label for label in labels)
    assert not any("minimum acceleration curve" in label for label in labels)
    assert any(label.startswith("f_i(alpha)") for label in labels)  # the thin curves are explained
    assert any(label.startswith("g_i(alpha)") for label in labels)
    # f = min_i f_i is the largest admissible sddot: its maximum is OLD's acceleration bound.
    bounds = old.problem.acceleration_bounds(0.4, sdot, "old")
    f = next(line for line in ax.lines if line.get_label().startswith("largest"))
    assert f.get_ydata().max() == pytest.approx(bounds.sddot_max, rel=1e-3)
    text = plots.title(figure)
    assert f"sdot = {sdot:.3g} 1/s" in text and f"{sdot:g}" not in text
    assert "case 5.1" in text and "OLD" in text and "reachability" in text


def test_titles_name_the_case_method_and_integrator():
    old_switching = plan_for("5.3", "old", "switching", 40)
    fixed = plan_for("5.1", "fixed", "reachability", 40, alpha=0.3)
    cases = [(plots.joint_torques(old_switching), ("case 5.3", "OLD", "switching")),
             (plots.end_effector_forces(old_switching), ("case 5.3", "OLD", "switching")),
             (plots.load_distribution(old_switching), ("case 5.3", "OLD", "switching")),
             (plots.wrench_norms(fixed), ("case 5.1", "fixed alpha = 0.3", "reachability")),
             (plots.joint_torques(fixed), ("case 5.1", "fixed alpha = 0.3", "reachability")),
             (plots.phase_plane(fixed), ("case 5.1", "fixed alpha = 0.3", "reachability")),
             (plots.alpha_curves(fixed.problem, 0.4, 3.0, fixed), ("case 5.1", "fixed alpha = 0.3", "reachability"))]
    for figure, words in cases:
        text = plots.title(figure)
        assert all(word in text for word in words), (text, words)


def test_every_figure_fits_inside_its_canvas():
    old, lpp = plan_for("5.1", "old"), plan_for("5.2", "lpp")
    figures = [plots.phase_plane([lpp, old]), plots.load_distribution(old), plots.joint_torques(old),
               plots.end_effector_forces(lpp), plots.wrench_norms(lpp),
               plots.alpha_curves(old.problem, 0.4, 3.0, old), plots.joint_torques(three_arm_plan()),
               plots.load_distribution(three_arm_plan())]
    for figure in figures:
        assert figure.get_layout_engine() is not None, plots.title(figure)
        assert fits_inside(figure), plots.title(figure)


def test_unconstrained_figure_would_fail_the_fit_check():
    figure = Figure(figsize=(3, 2))  # no layout engine: a large x-label falls off the bottom
    ax = figure.add_subplot()
    ax.set_xlabel("s", fontsize=30)
    assert not fits_inside(figure)


def test_joint_torque_limits_are_in_a_legend_and_ylabels_on_the_left():
    figure = plots.joint_torques(plan_for("5.1", "old"))
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert "torque limit" in labels and "planned torque" in labels
    grid = np.array(figure.axes).reshape(2, 3)
    assert all(ax.get_ylabel() for ax in grid[:, 0]) and not any(ax.get_ylabel() for ax in grid[:, 1:].ravel())


def test_joint_torques_grid_for_three_arms_and_six_joint_arms():
    three = three_arm_plan()
    figure = plots.joint_torques(three)
    assert len(figure.axes) == 3 * 3 and all(ax.get_visible() for ax in figure.axes)
    times = np.linspace(0.0, three.traversal_time, 400)
    np.testing.assert_allclose(figure.axes[7].lines[0].get_ydata(),
                               [three.torques.value(t)[7, 0] for t in times])  # arm 3 joint 2
    assert figure.axes[7].get_title() == "arm 3 joint 2"
    assert fits_inside(figure)
    ur5 = ur5_plan()
    figure = plots.joint_torques(ur5)
    assert len(figure.axes) == 2 * 6
    assert [ax.get_title() for ax in figure.axes[:6]] == list(ur5.problem.limits.names[:6])
    assert fits_inside(figure)


def test_wrench_norms_per_arm():
    three = three_arm_plan()
    figure = plots.wrench_norms(three)
    force, moment = figure.axes
    assert len(force.lines) == len(moment.lines) == 3
    times = force.lines[0].get_xdata()
    wrenches = np.array([three.wrenches.value(t).reshape(3, 6) for t in times])
    for arm in range(3):
        np.testing.assert_allclose(force.lines[arm].get_ydata(), np.linalg.norm(wrenches[:, arm, 3:], axis=1))
        np.testing.assert_allclose(moment.lines[arm].get_ydata(), np.linalg.norm(wrenches[:, arm, :3], axis=1))
    assert "three planar arms" in plots.title(figure) and "reachability" in plots.title(figure)
    assert fits_inside(figure)


def test_load_distribution_of_three_arms_shows_every_share():
    three = three_arm_plan()
    ax = plots.load_distribution(three).axes[0]
    assert len(ax.lines) == 3
    for arm, line in enumerate(ax.lines):
        np.testing.assert_allclose(line.get_ydata()[:-1], three.load_shares[:, arm])
    with pytest.raises(CmmsError, match="OLD or fixed"):
        plots.load_distribution(three_arm_plan("lpp", None))
