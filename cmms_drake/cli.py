"""``cmms-plan``: the paper's examples, and the other built-in systems, from the command line.

With no arguments it plans the paper's three cases with every method and both
integrators, prints the table of :mod:`cmms_drake.paper`, and writes the table
(CSV), the paper's figures (PNG) and a Meshcat recording of each case's
simulation (HTML) to the output folder. ``--system`` picks another built-in
system (:func:`~cmms_drake.three_planar_arms`, :func:`~cmms_drake.ur5_pair`).
"""

import argparse
import contextlib
import csv
import logging
import os
import re
import sys
import time

import numpy as np

from cmms_drake.errors import CmmsError, plain
from cmms_drake.paper import (CSV_HEADER, column_notes, csv_rows, format_table, method_label, paper_plans,
                              system_methods, system_plans, table_methods, table_rows)

CASES = ("5.1", "5.2", "5.3")
SYSTEMS = ("paper", "three_planar_arms", "ur5_pair")
#: The method the paper shows for each case (its figures and our recording).
PAPER_METHOD = {"5.1": "old", "5.2": "lpp", "5.3": "old"}
#: What --system ur5_pair plans: the URDF's torque and joint velocity limits, both enforced.
UR5_NOTE = "ur5_pair: planned within the URDF's joint velocity limits (3.15-3.2 rad/s) and its torque limits"

EPILOG = ("The table's columns: " + " ".join(column_notes(paper=True)) +
          " Figures: for each --integrator, the phase plane of the methods planned and, per method "
          "shown (--method, else the paper's method of each case, or every method of another system), "
          "its joint torques, end-effector forces or wrench norms, load distribution and f_i/g_i curves. "
          "A case a method or integrator cannot plan is reported in its table row; the others go on. "
          + UR5_NOTE + ".")


def parser():
    p = argparse.ArgumentParser(
        prog="cmms-plan",
        description="Time-optimal trajectories for several arms carrying one object (Moon and Ahmad): "
                    "prints the paper's Sec. 5 table beside ours (or the table of another built-in "
                    "system) and writes it (CSV), plots (PNG) and Meshcat recordings (HTML).",
        epilog=EPILOG)
    p.add_argument("--system", choices=SYSTEMS, default="paper",
                   help="built-in system: paper (the paper's two planar arms, cases by --case; default), "
                        "three_planar_arms, or ur5_pair (within its URDF's velocity limits)")
    p.add_argument("--case", choices=CASES, action="append",
                   help="paper case to run (repeat for several; default: all three); --system paper only")
    p.add_argument("--method", choices=("lpp", "old", "fixed"),
                   help="plan only this method (default: LPP, OLD and the equal split)")
    p.add_argument("--alpha", default=None,
                   help="the load split of --method fixed: arm 1's share in [0, 1] for two arms "
                        "(default 0.5), or one share per arm separated by commas, e.g. 0.5,0.25,0.25 "
                        "(default: equal shares)")
    p.add_argument("--integrator", choices=("reachability", "switching"), action="append",
                   help="integrator (repeat for both; default: both)")
    p.add_argument("--gridpoints", type=int, default=100, help="uniform gridpoints in s (default 100, at least 3)")
    p.add_argument("--torque-tolerance", default="0.01",
                   help="how far (relative) the planned torques may pass their limits between gridpoints "
                        "before the stages there are halved (default 0.01; 'none' skips the check)")
    p.add_argument("--max-refinements", type=int, default=4,
                   help="how many times stages past --torque-tolerance are halved and the path planned "
                        "again (default 4)")
    p.add_argument("--output", default="cmms_output", help="output folder (default ./cmms_output)")
    p.add_argument("--no-plots", action="store_true", help="write no PNG figures")
    p.add_argument("--no-simulation", action="store_true", help="simulate nothing, write no recordings")
    p.add_argument("--meshcat", action="store_true",
                   help="serve the Meshcat visualizer live (prints its URL; waits for Ctrl-C at the end)")
    return p


# ---------------------------------------------------------------------------------------------
# Options


def _system(args):
    """The non-paper system of ``args`` (None for --system paper)."""
    import cmms_drake
    if args.system == "three_planar_arms":
        return cmms_drake.three_planar_arms()
    if args.system == "ur5_pair":
        return cmms_drake.ur5_pair()
    return None


def _tolerance(text):
    if text.strip().lower() in ("none", "off"):
        return None
    try:
        value = float(text)
    except ValueError:
        raise CmmsError(f"--torque-tolerance must be a number >= 0 or 'none', got {plain(text)}") from None
    if not 0.0 <= value < np.inf:
        raise CmmsError(f"--torque-tolerance must be a finite number >= 0 or 'none', got {text}")
    return value


def _alpha(text, num_arms):
    """--alpha as plan() takes it: arm 1's share (two arms) or K shares; None if not given."""
    if text is None:
        return None
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise CmmsError(f"--alpha must be a number or {num_arms} numbers separated by commas, got {plain(text)}") \
            from None
    if len(values) == 1 and num_arms == 2:
        if not 0.0 <= values[0] <= 1.0:
            raise CmmsError(f"--alpha must lie in [0, 1] (arm 1's share), got {values[0]:g}")
        return values[0]
    if len(values) != num_arms:
        example = ",".join(f"{1.0 / num_arms:.3g}" for _ in range(num_arms))
        raise CmmsError(f"--alpha needs {num_arms} shares (one per arm, separated by commas, e.g. {example}) "
                        f"for {num_arms} arms, got {len(values)}")
    if min(values) < 0.0 or abs(sum(values) - 1.0) > 1e-9:
        raise CmmsError(f"--alpha shares must be >= 0 and sum to 1, got {text}")
    return values[0] if num_arms == 2 else tuple(values)


def _check(args, system):
    """Refuse what the options cannot do; returns the plan() options and the (method, alpha) list
    (None: the default methods)."""
    if args.gridpoints < 3:
        raise CmmsError(f"--gridpoints must be at least 3, got {args.gridpoints}")
    if args.max_refinements < 0:
        raise CmmsError(f"--max-refinements must be at least 0, got {args.max_refinements}")
    if args.alpha is not None and args.method != "fixed":
        raise CmmsError("--alpha is the load split of --method fixed: add --method fixed, or drop --alpha"
                        + (" (OLD chooses its own split)" if args.method == "old" else ""))
    if args.case and system is not None:
        raise CmmsError(f"--case picks a paper case: it needs --system paper, not --system {args.system}")
    num_arms = 2 if system is None else system.num_arms
    alpha = _alpha(args.alpha, num_arms)
    options = {"torque_tolerance": _tolerance(args.torque_tolerance), "max_refinements": args.max_refinements}
    if args.method is None:
        return options, None
    if args.method == "fixed" and alpha is None:
        alpha = 0.5 if num_arms == 2 else (1.0 / num_arms,) * num_arms
    return options, [(args.method, alpha if args.method == "fixed" else None)]


# ---------------------------------------------------------------------------------------------
# Messages for command-line users

#: Python-API advice in the package's messages, and the command line's words for it.
_ADVICE = (
    (re.compile(r"integrator\s*=\s*['\"]reachability['\"]"), "--integrator reachability"),
    (re.compile(r"integrator\s*=\s*['\"]switching['\"]"), "--integrator switching"),
    (re.compile(r"\btorque_tolerance\b"), "--torque-tolerance"),
    (re.compile(r"\bmax_refinements\b"), "--max-refinements"),
    (re.compile(r"\bnum_gridpoints\b"), "--gridpoints"),
    (re.compile(r"\bmore gridpoints\b"), "more --gridpoints"),
    (re.compile(r"\bwith alpha= shares\b"), "with --alpha shares"),
    (re.compile(r"\balpha=(?=[\s)]|$)"), "--alpha"),
    (re.compile(r"\bmethod '(lpp|old|fixed)'"), r"--method \1"),
    (re.compile(r"'(lpp|fixed)' or '(lpp|fixed)'"), r"--method \1 or --method \2"),
)
#: numpy scalars as Python's repr shows them since numpy 2: np.float64(1.59425) -> 1.59425.
_NUMPY_SCALAR = re.compile(r"\bnp\.(?:float|int|uint|bool|complex)\w*\(([^()]*)\)")
_NUMPY_ARRAY = re.compile(r"\barray\((\[[^()]*\])(?:,\s*dtype=[\w.]+)?\)")


def cli_message(text, integrator=None):
    """A package message as a command-line user reads it: numbers, not numpy reprs, and the
    flags where it advises Python keyword arguments (``integrator`` is the one that failed: the
    advice "the interpolation discretization" means --integrator reachability, which uses it)."""
    text = _NUMPY_SCALAR.sub(r"\1", str(text))
    text = _NUMPY_ARRAY.sub(r"\1", text)
    if integrator == "switching":
        text = text.replace("the interpolation discretization", "--integrator reachability (it interpolates)")
    else:
        text = re.sub(r"the interpolation discretization, or ", "or ", text)
    for pattern, replacement in _ADVICE:
        text = pattern.sub(replacement, text)
    return text


# ---------------------------------------------------------------------------------------------
# The run

class _Target:
    """What one block of the table covers: a paper case, or a built-in system."""

    def __init__(self, key, title, system, case=None):
        self.key, self.title, self.system, self.case = key, title, system, case


def _targets(args, system):
    if system is None:
        from cmms_drake.scenario import paper_scenario
        return [_Target(f"case_{case}", f"case {case}", paper_scenario(case), case)
                for case in dict.fromkeys(args.case or CASES)]
    return [_Target(args.system, args.system, system)]


def _methods_of(target, methods):
    if methods is not None:
        return methods
    return table_methods(target.case) if target.case is not None else system_methods(target.system)


def _token(label):
    """A method label as a file name part: "fixed a=0.5" -> "fixed_a0.5"."""
    return re.sub(r"[^A-Za-z0-9.]+", "_", label.replace("=", "")).strip("_")


def _ok(plans, label, integrator):
    result = plans.get((label, integrator))
    return None if result is None or isinstance(result, Exception) else result


def _figure_lists(target, args, methods):
    """Method labels of the figures: (the phase plane's, those with torques and forces, those
    with load shares). The paper's cases without --method: LPP and OLD in the phase plane, the
    paper's method of the case in detail and OLD's load split (the paper's Figures 3 and 5-7)."""
    labels = [method_label(method, alpha) for method, alpha in methods]
    if args.method is not None or target.case is None:
        return labels, labels, labels
    return ["lpp", "old"], [PAPER_METHOD[target.case]], ["old"]


def _figures(target, args, plans, methods, integrators):
    """The figures of ``target`` as PNG files in the output folder (each file's PNG "Title" is
    its figure's title); returns their paths."""
    from cmms_drake import plots
    overlaid, detailed, split = _figure_lists(target, args, methods)
    paths = []

    def save(draw, name):
        try:
            figure = draw()
        except CmmsError as error:  # e.g. a plan whose wrenches cannot be sampled: the others go on
            print(f"cmms-plan: warning: {target.title}: no {name} figure: {cli_message(error)}", file=sys.stderr)
            return
        paths.append(os.path.join(args.output, f"{target.key}_{name}.png"))
        figure.savefig(paths[-1], dpi=110, metadata={"Title": plots.title(figure)})

    for integrator in integrators:
        drawn = [p for p in (_ok(plans, label, integrator) for label in overlaid) if p is not None]
        if drawn:
            save(lambda: plots.phase_plane(drawn), f"{integrator}_phase_plane")
        for label in dict.fromkeys(detailed + split):
            result = _ok(plans, label, integrator)
            if result is None:
                continue
            name = f"{_token(label)}_{integrator}"
            if label in detailed:
                save(lambda: plots.joint_torques(result), f"{name}_joint_torques")
                if target.case is not None:
                    save(lambda: plots.end_effector_forces(result), f"{name}_end_effector_forces")
                else:
                    save(lambda: plots.wrench_norms(result), f"{name}_wrench_norms")
            if label in split and result.load_shares is not None:
                save(lambda: plots.load_distribution(result), f"{name}_load_distribution")
                if target.case is not None:
                    sdot = 0.5 * float(result.sdot.max())
                    save(lambda: plots.alpha_curves(result.problem, 0.4, sdot, result), f"{name}_alpha_curves")
    return paths


@contextlib.contextmanager
def _drake_log(quiet):
    """Drake's log at WARNING while ``quiet`` (a Meshcat for the recordings logs "Meshcat
    listening ..." at INFO when created), restored after."""
    logger = logging.getLogger("drake")
    level = logger.level
    if quiet:
        logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        logger.setLevel(level)


def _recording(target, args, plans, methods, integrators, meshcat):
    """Simulate the shown method's plan (the first integrator that planned it); the path and result."""
    from cmms_drake.simulation import simulate
    if args.method is not None:
        label = method_label(*methods[0])
    else:
        label = PAPER_METHOD[target.case] if target.case is not None else "lpp"
    for integrator in integrators:
        result = _ok(plans, label, integrator)
        if result is not None:
            path = os.path.join(args.output, f"{target.key}_{_token(label)}_{integrator}_simulation.html")
            with _drake_log(quiet=meshcat is None):
                return path, simulate(result, html_path=path, meshcat=meshcat)
    return None, None


class _Progress:
    """A tqdm bar on stderr over the plans, figures and simulation of each case of a multi-case
    run (none for one case or system); its lines go to stdout through it."""

    def __init__(self, total, enabled):
        self.bar = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit="step", file=sys.stderr, leave=False, dynamic_ncols=True)

    def describe(self, text):
        if self.bar is not None:
            self.bar.set_description_str(text, refresh=True)

    def step(self, *_):
        if self.bar is not None:
            self.bar.update(1)

    def write(self, text):
        if self.bar is not None:
            self.bar.write(text, file=sys.stdout)
        else:
            print(text, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def run(args):
    system = _system(args)
    options, methods = _check(args, system)
    targets = _targets(args, system)
    integrators = tuple(dict.fromkeys(args.integrator or ("reachability", "switching")))
    os.makedirs(args.output, exist_ok=True)
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat
        meshcat = StartMeshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    if args.system == "ur5_pair":
        print(UR5_NOTE, flush=True)
    steps = sum(len(_methods_of(t, methods)) * len(integrators) + 2 - args.no_plots - args.no_simulation
                for t in targets)
    progress = _Progress(steps, enabled=len(targets) > 1)
    rows = []
    try:
        for target in targets:
            started = time.perf_counter()
            planned = _methods_of(target, methods)
            progress.describe(f"{target.title}: planning")
            kwargs = dict(keep_errors=True, progress=progress.step, **options)
            plans = (paper_plans(target.case, args.gridpoints, integrators, methods, **kwargs)
                     if target.case is not None
                     else system_plans(target.system, planned, args.gridpoints, integrators, **kwargs))
            rows += table_rows(target.title if target.case is None else target.case, plans,
                               error_text=lambda error, integrator: f"{type(error).__name__}: "
                                                                    f"{cli_message(error, integrator)}")
            written = []
            if not args.no_plots:
                progress.describe(f"{target.title}: figures")
                written = _figures(target, args, plans, planned, integrators)
                progress.step()
            note = ""
            failed = sum(isinstance(p, Exception) for p in plans.values())
            if failed:
                note += f", {failed} of {len(plans)} plans failed (see the table)"
            if not args.no_simulation:
                progress.describe(f"{target.title}: simulating")
                path, simulated = _recording(target, args, plans, planned, integrators, meshcat)
                progress.step()
                if path is None:
                    note += ", nothing to simulate"
                else:
                    written.append(path)
                    note += f", simulated (max tracking error {1e3 * simulated.max_tracking_error:.2f} mm)"
            progress.write(f"{target.title}: planned{note} in {time.perf_counter() - started:.1f} s; "
                           f"wrote {len(written)} file{'s' if len(written) != 1 else ''}")
    finally:
        progress.close()
    print(format_table(rows, footer=True))
    path = os.path.join(args.output, "table.csv")
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(CSV_HEADER)
        writer.writerows(csv_rows(rows))
    others = [name for name, skipped in (("the figures", args.no_plots), ("the recordings", args.no_simulation))
              if not skipped]
    print(f"wrote {path}" + (f" and {' and '.join(others)} in {args.output}/" if others else ""))
    return meshcat


class _WarningHandler(logging.Handler):
    """cmms_drake's warnings (e.g. meshes replaced in a robot model) as one cmms-plan line each."""

    def emit(self, record):
        print(f"cmms-plan: warning: {cli_message(record.getMessage())}", file=sys.stderr, flush=True)


def main(argv=None):
    args = parser().parse_args(argv)
    logger = logging.getLogger("cmms_drake")
    handler = _WarningHandler(logging.WARNING)
    logger.addHandler(handler)
    try:
        meshcat = run(args)
    except (CmmsError, OSError) as error:
        print(f"cmms-plan: error: {cli_message(error)}", file=sys.stderr)
        return 2
    finally:
        logger.removeHandler(handler)
    if meshcat is not None:
        print("serving Meshcat; press Ctrl-C to stop", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
