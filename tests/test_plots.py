"""The paper's figures on the Agg backend."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from matplotlib.figure import Figure

from cmms_drake import CmmsError, plots
from cmms_drake.planning import maximum_velocity_curve
from conftest import plan_for, problem_for


def test_phase_plane_overlays_plans_with_mvc_and_switches(tmp_path):
    lpp, old = plan_for("5.2", "lpp"), plan_for("5.2", "old")
    figure = plots.phase_plane([lpp, old])
    assert isinstance(figure, Figure)
    ax = figure.axes[0]
    assert len(ax.lines) == 2 * 2 + 2  # profile and MVC per plan, one switching point each
    np.testing.assert_allclose(ax.lines[0].get_ydata(), lpp.sdot)
    figure.savefig(tmp_path / "phase.png")
    assert (tmp_path / "phase.png").stat().st_size > 10_000


def test_mvc_lies_above_the_profile():
    plan = plan_for("5.1", "old")
    mvc = maximum_velocity_curve(plan)
    assert mvc.shape == plan.sdot.shape and np.all(mvc >= plan.sdot - 1e-9)


def test_other_figures():
    old, lpp = plan_for("5.3", "old"), plan_for("5.2", "lpp")
    alpha = plots.load_distribution(old).axes[0]
    np.testing.assert_allclose(alpha.lines[0].get_ydata()[:-1], old.alpha[:len(alpha.lines[0].get_ydata()) - 1])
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
