"""The paper's figures for any plan (matplotlib; each function returns its ``Figure``).

Figures 5a, 6a, 7a: :func:`phase_plane`; 5b, 7b: :func:`load_distribution`;
5c, 6c, 7c: :func:`joint_torques`; 6b: :func:`end_effector_forces`;
Figure 3: :func:`alpha_curves`. They draw on ``matplotlib.figure.Figure``
directly, so they work with any backend (Agg included) and never open a window.
"""

import numpy as np
from matplotlib.figure import Figure

from cmms_drake.dynamics import path_frame_matrices
from cmms_drake.errors import CmmsError
from cmms_drake.old import acceleration_curves, limit_curves, load_split_rows
from cmms_drake.planning import maximum_velocity_curve
from cmms_drake.system import as_system


def _name(what):
    """How a figure names what it shows: "case 5.1" for a paper scenario, else the system's name."""
    case = getattr(what, "case", None)
    return f"case {case}" if case is not None else as_system(what).name


def _label(plan):
    return f"{plan.method.upper()} ({plan.integrator}), {1e3 * plan.traversal_time:.1f} ms"


def phase_plane(plans, mvc=True):
    """sdot over s for one plan or several overlaid, with the MVC and the switching points."""
    plans = list(plans) if isinstance(plans, (list, tuple)) else [plans]
    if not plans:
        raise CmmsError("phase_plane needs at least one plan")
    figure = Figure(figsize=(6.4, 4.2))
    ax = figure.add_subplot()
    for plan in plans:
        line, = ax.plot(plan.gridpoints, plan.sdot, label=_label(plan))
        if mvc:
            ax.plot(plan.gridpoints, maximum_velocity_curve(plan), "--", color=line.get_color(), lw=0.8,
                    label=f"{plan.method.upper()} maximum-velocity curve")
        for s in plan.switching_points:
            ax.plot(s, np.interp(s, plan.gridpoints, plan.sdot), "o", color=line.get_color())
    ax.set(xlabel="s", ylabel="sdot (1/s)", title=f"Phase plane, {_name(plans[0].scenario)}", xlim=(0, 1))
    top = max(plan.sdot.max() for plan in plans)
    ax.set_ylim(0, 1.6 * top)
    ax.legend(fontsize=8)
    return figure


def load_distribution(plan):
    """alpha(s): arm 1's share of the required wrench along the path (Figures 5b, 7b)."""
    if plan.alpha is None:
        raise CmmsError("load_distribution needs an OLD or fixed-split plan (LPP has no alpha)")
    figure = Figure(figsize=(6.4, 3.2))
    ax = figure.add_subplot()
    ax.step(plan.gridpoints[:-1], plan.alpha, where="post")
    ax.set(xlabel="s", ylabel="alpha (share of arm 1)", ylim=(-0.05, 1.05), xlim=(0, 1),
           title=f"Load distribution, {_name(plan.scenario)}")
    return figure


def _samples(plan, count=400):
    times = np.linspace(0.0, plan.traversal_time, count)
    return times, np.array([plan.torques.value(t).ravel() for t in times])


def joint_torques(plan):
    """Joint torques over time against their limits (Figures 5c, 6c, 7c)."""
    times, torques = _samples(plan)
    limits, names = plan.problem.torque_limits, plan.problem.limits.names
    slices = plan.problem.dynamics.slices
    columns = max(part.stop - part.start for part in slices)
    figure = Figure(figsize=(2.7 * columns, 2.5 * len(slices)))
    axes = figure.subplots(len(slices), columns, sharex=True, squeeze=False)
    for arm, part in enumerate(slices):
        for column, ax in enumerate(axes[arm]):
            k = part.start + column
            if k >= part.stop:
                ax.set_visible(False)
                continue
            ax.plot(times, torques[:, k])
            if np.isfinite(limits[k]):
                ax.axhline(limits[k], color="k", lw=0.6, ls=":")
                ax.axhline(-limits[k], color="k", lw=0.6, ls=":")
                ax.set_ylim(-1.15 * limits[k], 1.15 * limits[k])
            ax.set_title(names[k], fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel("torque (N m)")
    figure.suptitle(f"Joint torques, {_name(plan.scenario)}: {_label(plan)}")
    return figure


def end_effector_forces(plan):
    """Each arm's tangential and normal force and its moment about the binormal, in the path
    frame of eq. (8) (Figure 6b; in the paper's plane the binormal is the plane's normal)."""
    times = np.linspace(0.0, plan.traversal_time, 300)
    frames = path_frame_matrices(plan.problem.dynamics.pose_path, plan.path_parameter(times))
    wrenches = np.array([plan.wrenches.value(t).reshape(-1, 6) for t in times])
    resolved = np.einsum("mij,maj->mai", frames, wrenches)  # (M, arm, component)
    figure = Figure(figsize=(8, 3.4))
    axes = figure.subplots(1, 3)
    components = [(0, "tangential force f_t (N)"), (1, "normal force f_n (N)"), (5, "moment m_b (N m)")]
    for ax, (component, name) in zip(axes, components):
        for arm, arm_name in enumerate(plan.system.arm_names()):
            ax.plot(times, resolved[:, arm, component], label=arm_name)
        ax.set(xlabel="t (s)", title=name)
    bounds = plan.system.internal_force_limits
    if bounds is not None:
        for ax, (component, _) in zip(axes, components):
            for limit in (bounds[0][0, component], bounds[1][0, component]):
                if np.isfinite(limit):
                    ax.axhline(limit, color="k", lw=0.6, ls=":")
    axes[0].legend(fontsize=8)
    figure.suptitle(f"End-effector forces, {_name(plan.scenario)}: {_label(plan)}")
    figure.tight_layout()
    return figure


def alpha_curves(problem, s, sdot):
    """f_i(alpha) and g_i(alpha) of eq. (31) at (s, sdot), the curves f and g and alpha* (Figure 3)."""
    line, _ = problem.share_line("old")
    rows = load_split_rows(problem.dynamics.evaluate(s), sdot, problem.internal_wrench,
                           problem.torque_limits, line)
    alphas = np.linspace(0.0, 1.0, 801)
    f_rows, g_rows = limit_curves(rows, alphas)
    f, g = acceleration_curves(rows, alphas)
    bounds = problem.acceleration_bounds(s, sdot, "old")
    figure = Figure(figsize=(6.4, 4.4))
    ax = figure.add_subplot()
    for k in range(f_rows.shape[0]):
        ax.plot(alphas, f_rows[k], color="tab:blue", lw=0.5, alpha=0.6)
        ax.plot(alphas, g_rows[k], color="tab:orange", lw=0.5, alpha=0.6)
    ax.plot(alphas, f, color="tab:blue", lw=2, label="f(alpha): minimum acceleration curve")
    ax.plot(alphas, g, color="tab:orange", lw=2, label="g(alpha): maximum acceleration curve")
    ax.plot(bounds.alpha_max, bounds.sddot_max, "o", color="tab:blue", label=f"alpha* = {bounds.alpha_max:.3f} (accel.)")
    ax.plot(bounds.alpha_min, bounds.sddot_min, "s", color="tab:orange",
            label=f"alpha* = {bounds.alpha_min:.3f} (decel.)")
    span = max(abs(bounds.sddot_max), abs(bounds.sddot_min))
    ax.set(xlabel="alpha", ylabel="sddot (1/s^2)", ylim=(-3 * span, 3 * span), xlim=(0, 1),
           title=f"f_i and g_i at s = {s:g}, sdot = {sdot:g} 1/s ({_name(problem.scenario)})")
    ax.legend(fontsize=7, loc="lower left")
    return figure
