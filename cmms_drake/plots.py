"""The paper's figures for any plan (matplotlib; each function returns its ``Figure``).

Figures 5a, 6a, 7a: :func:`phase_plane`; 5b, 7b: :func:`load_distribution`;
5c, 6c, 7c: :func:`joint_torques`; 6b: :func:`end_effector_forces`;
Figure 3: :func:`alpha_curves`; beyond the paper, for K arms and spatial paths:
:func:`wrench_norms`. They draw on ``matplotlib.figure.Figure`` directly (with
the constrained layout, so no label is clipped), so they work with any backend
(Agg included) and never open a window. Every title names the case (or the
system), the method and the integrator; :func:`title` reads it back.
"""

import numpy as np
from matplotlib.figure import Figure

from cmms_drake.dynamics import path_frame_matrices
from cmms_drake.errors import CmmsError
from cmms_drake.old import acceleration_curves, limit_curves, load_split_rows
from cmms_drake.planning import maximum_velocity_curve
from cmms_drake.system import as_system
from cmms_drake.sweep_plots import sweep_map, sweep_times  # noqa: F401 (the sweeps' figures, here too)

#: How the limits are drawn in every figure.
_LIMIT_STYLE = dict(color="k", lw=0.7, ls=":")


def _name(what):
    """How a figure names what it shows: "case 5.1" for a paper scenario, else the system's name."""
    case = getattr(what, "case", None)
    return f"case {case}" if case is not None else as_system(what).name


def method_label(plan):
    """The plan's method as figures name it: "LPP", "OLD", "fixed alpha = 0.5" or the K shares."""
    if plan.method != "fixed":
        return plan.method.upper()
    shares = np.atleast_1d(plan.fixed_alpha)
    if shares.size == 1:
        return f"fixed alpha = {float(shares[0]):g}"
    if np.allclose(shares, shares[0]):
        return f"fixed equal split (1/{shares.size} each)"
    return "fixed shares (" + ", ".join(f"{float(a):.3g}" for a in shares) + ")"


def describe(plan):
    """What a plan's figure shows: "<case or system>, <method>, <integrator>"."""
    return f"{_name(plan.scenario)}, {method_label(plan)}, {plan.integrator}"


def _label(plan):
    return f"{method_label(plan)} ({plan.integrator}), {1e3 * plan.traversal_time:.1f} ms"


def title(figure):
    """The title a figure of this module carries (its suptitle, else its first axes' title)."""
    if figure._suptitle is not None and figure._suptitle.get_text():
        return figure._suptitle.get_text()
    return figure.axes[0].get_title() if figure.axes else ""


def _figure(width, height):
    return Figure(figsize=(width, height), layout="constrained")


def phase_plane(plans, mvc=True):
    """sdot over s for one plan or several overlaid, with the MVC and the switching points."""
    plans = list(plans) if isinstance(plans, (list, tuple)) else [plans]
    if not plans:
        raise CmmsError("phase_plane needs at least one plan")
    figure = _figure(9.6, 4.4)
    ax = figure.add_subplot()
    for plan in plans:
        line, = ax.plot(plan.gridpoints, plan.sdot, label=_label(plan))
        if mvc:
            ax.plot(plan.gridpoints, maximum_velocity_curve(plan), "--", color=line.get_color(), lw=0.8,
                    label=f"{method_label(plan)} maximum-velocity curve")
        if plan.switching_points.size:
            where = ", ".join(f"{s:.3f}" for s in plan.switching_points)
            ax.plot(plan.switching_points, np.interp(plan.switching_points, plan.gridpoints, plan.sdot), "o",
                    color=line.get_color(), label=f"{method_label(plan)} switching point, s = {where}")
    integrators = sorted({plan.integrator for plan in plans})
    methods = ", ".join(dict.fromkeys(method_label(plan) for plan in plans))
    ax.set(xlabel="s", ylabel="sdot (1/s)", xlim=(0, 1),
           title=f"Phase plane, {_name(plans[0].scenario)}: {methods} ({', '.join(integrators)})")
    ax.title.set_fontsize(10)
    top = max(plan.sdot.max() for plan in plans)
    ax.set_ylim(0, 1.6 * top)
    figure.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=7)
    return figure


def load_distribution(plan):
    """Each arm's share of the required wrench per stage along the path (Figures 5b, 7b).

    Two arms: alpha(s), arm 1's share (arm 2 carries 1 - alpha); K > 2 arms (a fixed split):
    every arm's share from ``plan.load_shares`` (N, K). A stage's share holds over
    [s_i, s_{i+1}]; the line's data are the shares at the gridpoints, the last repeated.
    """
    if plan.load_shares is None:
        raise CmmsError("load_distribution needs an OLD or fixed-split plan (LPP has no alpha)")
    figure = _figure(6.4, 3.4)
    ax = figure.add_subplot()
    columns = [plan.alpha] if plan.alpha is not None else list(plan.load_shares.T)
    names = plan.system.arm_names()
    for arm, shares in enumerate(columns):
        label = f"{names[arm]}'s share" + (" (alpha)" if plan.alpha is not None else "")
        ax.step(plan.gridpoints, np.append(shares, shares[-1]), where="post", label=label,
                ls=("-", "--", "-.", ":")[arm % 4], lw=1.5 + 0.5 * (arm == 0))
    ylabel = "alpha (share of arm 1)" if plan.alpha is not None else "load share"
    ax.set(xlabel="s", ylabel=ylabel, ylim=(-0.05, 1.05), xlim=(0, 1),
           title=f"Load distribution, {describe(plan)}")
    ax.title.set_fontsize(10)
    if len(columns) > 1:
        ax.legend(fontsize=8)
    return figure


def _samples(plan, count=400):
    times = np.linspace(0.0, plan.traversal_time, count)
    return times, np.array([plan.torques.value(t).ravel() for t in times])


def joint_torques(plan):
    """Joint torques over time against their limits (Figures 5c, 6c, 7c): a grid of K arms
    (rows) by their joints (columns; the axes of joints an arm lacks are hidden)."""
    times, torques = _samples(plan)
    limits, names = plan.problem.torque_limits, plan.problem.limits.names
    slices = plan.problem.dynamics.slices
    columns = max(part.stop - part.start for part in slices)
    figure = _figure(max(6.4, 2.5 * columns), 0.6 + 2.2 * len(slices))
    axes = figure.subplots(len(slices), columns, sharex=True, squeeze=False)
    handles = {}
    for arm, part in enumerate(slices):
        for column, ax in enumerate(axes[arm]):
            k = part.start + column
            if k >= part.stop:
                ax.set_visible(False)
                continue
            handles["planned torque"], = ax.plot(times, torques[:, k])
            if np.isfinite(limits[k]):
                handles["torque limit"] = ax.axhline(limits[k], **_LIMIT_STYLE)
                ax.axhline(-limits[k], **_LIMIT_STYLE)
                ax.set_ylim(-1.15 * limits[k], 1.15 * limits[k])
            ax.set_title(names[k], fontsize=9)
            ax.tick_params(labelsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel("torque (N m)")
    figure.suptitle(f"Joint torques, {describe(plan)}, {1e3 * plan.traversal_time:.1f} ms", fontsize=11)
    figure.legend(list(handles.values()), list(handles), loc="outside lower center", ncols=len(handles),
                  fontsize=8)
    return figure


def end_effector_forces(plan):
    """Each arm's tangential and normal force and its moment about the binormal, in the path
    frame of eq. (8) (Figure 6b; in the paper's plane the binormal is the plane's normal)."""
    times = np.linspace(0.0, plan.traversal_time, 300)
    frames = path_frame_matrices(plan.problem.dynamics.pose_path, plan.path_parameter(times))
    wrenches = np.array([plan.wrenches.value(t).reshape(-1, 6) for t in times])
    resolved = np.einsum("mij,maj->mai", frames, wrenches)  # (M, arm, component)
    figure = _figure(9.0, 3.6)
    axes = figure.subplots(1, 3)
    components = [(0, "tangential force f_t (N)"), (1, "normal force f_n (N)"), (5, "moment m_b (N m)")]
    for ax, (component, name) in zip(axes, components):
        for arm, arm_name in enumerate(plan.system.arm_names()):
            ax.plot(times, resolved[:, arm, component], label=arm_name)
        ax.set_xlabel("t (s)")
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=8)
    bounds = plan.system.internal_force_limits
    if bounds is not None:
        drawn = False
        for ax, (component, _) in zip(axes, components):
            for limit in (bounds[0][0, component], bounds[1][0, component]):
                if np.isfinite(limit):
                    ax.axhline(limit, label=None if drawn else "internal-force limit", **_LIMIT_STYLE)
                    drawn = True
    handles, labels = [], []
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    figure.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=8)
    figure.suptitle(f"End-effector forces (path frame), {describe(plan)}", fontsize=11)
    return figure


def wrench_norms(plan):
    """Each arm's |force| (N) and |moment| (N m) over time, at the object's centre of mass in
    the world frame: the size of what every arm carries, for any number of arms and any path."""
    times = np.linspace(0.0, plan.traversal_time, 300)
    wrenches = np.array([plan.wrenches.value(t).reshape(-1, 6) for t in times])  # (M, arm, [m; f])
    figure = _figure(8.0, 3.4)
    axes = figure.subplots(1, 2, sharex=True)
    for ax, rows, name in ((axes[0], slice(3, 6), "|force| (N)"), (axes[1], slice(0, 3), "|moment| (N m)")):
        for arm, arm_name in enumerate(plan.system.arm_names()):
            ax.plot(times, np.linalg.norm(wrenches[:, arm, rows], axis=1), label=arm_name)
        ax.set_xlabel("t (s)")
        ax.set_title(name, fontsize=9)
        ax.set_ylim(bottom=0.0)
        ax.tick_params(labelsize=8)
    figure.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center",
                  ncols=plan.system.num_arms, fontsize=8)
    figure.suptitle(f"End-effector wrench norms, {describe(plan)}", fontsize=11)
    return figure


def alpha_curves(problem, s, sdot, plan=None):
    """The limit curves f_i(alpha), g_i(alpha) of eq. (31) at (s, sdot), their envelopes f and g
    and the optimal splits alpha* (Figure 3; two arms).

    Each torque row i (a joint of either arm at its upper or lower limit) bounds sddot from
    above by f_i and from below by g_i (thin lines); the admissible sddot at a split alpha is
    [g(alpha), f(alpha)] with f = min_i f_i, the largest admissible sddot, and g = max_i g_i, the
    smallest (the paper's f and g: it calls f the "minimum acceleration curve" as the minimum
    over i). OLD accelerates at the alpha* maximizing f and brakes at the one minimizing g.

    ``plan`` (optional) is where ``sdot`` comes from: its method and integrator go into the
    title, and a fixed split's alpha is marked.
    """
    line, _ = problem.share_line("old")
    rows = load_split_rows(problem.dynamics.evaluate(s), sdot, problem.internal_wrench,
                           problem.torque_limits, line)
    alphas = np.linspace(0.0, 1.0, 801)
    f_rows, g_rows = limit_curves(rows, alphas)
    f, g = acceleration_curves(rows, alphas)
    bounds = problem.acceleration_bounds(s, sdot, "old")
    figure = _figure(6.8, 4.8)
    ax = figure.add_subplot()
    for k in range(f_rows.shape[0]):
        ax.plot(alphas, f_rows[k], color="tab:blue", lw=0.5, alpha=0.6,
                label="f_i(alpha): per-joint limit curves, sddot <= f_i (one per joint)" if k == 0 else None)
        ax.plot(alphas, g_rows[k], color="tab:orange", lw=0.5, alpha=0.6,
                label="g_i(alpha): per-joint limit curves, sddot >= g_i (one per joint)" if k == 0 else None)
    ax.plot(alphas, f, color="tab:blue", lw=2, label="largest admissible sddot, min_i f_i (the paper's f(alpha))")
    ax.plot(alphas, g, color="tab:orange", lw=2, label="smallest admissible sddot, max_i g_i (the paper's g(alpha))")
    ax.plot(bounds.alpha_max, bounds.sddot_max, "o", color="tab:blue",
            label=f"alpha* = {bounds.alpha_max:.3f} (accel.: sddot = {bounds.sddot_max:.3g} 1/s^2)")
    ax.plot(bounds.alpha_min, bounds.sddot_min, "s", color="tab:orange",
            label=f"alpha* = {bounds.alpha_min:.3f} (decel.: sddot = {bounds.sddot_min:.3g} 1/s^2)")
    if plan is not None and plan.method == "fixed" and np.ndim(plan.fixed_alpha) == 0:
        ax.axvline(plan.fixed_alpha, color="tab:green", lw=1.0, ls="--",
                   label=f"the fixed split alpha = {plan.fixed_alpha:g}")
    span = max(abs(bounds.sddot_max), abs(bounds.sddot_min))
    ax.set(xlabel="alpha (share of arm 1)", ylabel="sddot (1/s^2)", ylim=(-3 * span, 3 * span), xlim=(0, 1))
    source = "" if plan is None else f"; sdot from the {method_label(plan)} ({plan.integrator}) plan"
    ax.set_title(f"Load-split limit curves at s = {s:.3g}, sdot = {sdot:.3g} 1/s\n"
                 f"{_name(problem.scenario)}, OLD's bounds{source}", fontsize=10)
    ax.legend(fontsize=7, loc="lower left")
    return figure
