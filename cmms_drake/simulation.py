"""Simulating a plan on the closed-chain plant, with a Meshcat recording.

``build_simulation`` makes the diagram: a discrete ``MultibodyPlant`` (SAP)
with all arms and the object as a free body held at every grasp by weld
constraints (ball constraints at the grasp points for soft contact) (compliant: expect micrometres of drift, not exact closure), the
:class:`~cmms_drake.systems.CmmsPlanner`, joint PD on the planned state
(``PidController``), the feedforward torques added, saturated at the torque
limits, into the plant's actuation input, and a Meshcat visualizer.
"""

import os
from typing import NamedTuple

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Meshcat, MeshcatVisualizer
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import BodyIndex
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, DiscreteContactApproximation
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, MatrixGain, Saturation, VectorLogSink

from cmms_drake.errors import CmmsError, plain
from cmms_drake.model import add_cmms_model
from cmms_drake.system import as_system
from cmms_drake.systems import CmmsPlanner

#: Default joint PD gains (per joint): stiffness N m/rad and damping N m s/rad.
DEFAULT_KP = 400.0
DEFAULT_KD = 40.0
DEFAULT_TIME_STEP = 1e-3
#: Rest held after the plan ends, s.
DEFAULT_HOLD = 0.2
#: The longest rest simulate() holds after the plan, s.
MAX_HOLD = 100.0


class Simulation(NamedTuple):
    """Handles into the diagram of :func:`build_simulation`."""

    diagram: object
    plant: object
    model: object
    planner: CmmsPlanner
    visualizer: object
    state_log: VectorLogSink
    torque_log: VectorLogSink


class SimulationResult(NamedTuple):
    """What :func:`simulate` measured.

    Attributes:
        times: sample times, shape (M,), s.
        object_positions: the object's simulated centre of mass, shape (M, 3), world, m.
        planned_object_positions: the plan's, shape (M, 3), m.
        torques: joint torques applied (after saturation), shape (M, n), N m.
        max_tracking_error: max distance between the two positions, m.
        final_error: distance at the last sample (the end of the hold), m.
        html_path: where the Meshcat recording was written, or None.
    """

    times: np.ndarray
    object_positions: np.ndarray
    planned_object_positions: np.ndarray
    torques: np.ndarray
    max_tracking_error: float
    final_error: float
    html_path: object


def _arm_state_projection(plant, model):
    """Rows picking all arms' q then v (the planner's joint order) from the plant's state, (2 n, nx)."""
    nq = plant.num_positions()
    K = len(model.arms)
    q = np.concatenate([model.arm_position_indices(k) for k in range(K)])
    v = np.concatenate([model.arm_velocity_indices(k) for k in range(K)])
    rows = list(q) + list(nq + v)
    projection = np.zeros((len(rows), plant.num_multibody_states()))
    projection[np.arange(len(rows)), rows] = 1.0
    return projection


def build_simulation(scenario, plan, time_step=DEFAULT_TIME_STEP, pd=True, kp=DEFAULT_KP, kd=DEFAULT_KD,
                     meshcat=None):
    """The simulation diagram of ``plan`` (see the module docstring); returns a :class:`Simulation`.

    Args:
        scenario: the plan's :class:`~cmms_drake.system.CooperativeSystem` (or paper Scenario).
        plan: a :class:`~cmms_drake.trajectories.Plan`.
        time_step: the discrete plant's period, s.
        pd: joint PD on the planned state (True) or pure feedforward (False).
        kp, kd: PD gains per joint (N m/rad, N m s/rad).
        meshcat: a ``Meshcat`` to visualize in, or None for no visualizer.
    """
    if time_step <= 0 or not np.isfinite(time_step):
        raise CmmsError(f"time_step must be a positive number of seconds, got {plain(time_step)}")
    system = as_system(scenario)
    if as_system(plan.scenario) is not system:
        raise CmmsError("build_simulation was given a plan of another system than its own")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    model = add_cmms_model(plant, system)
    for arm, tip in zip(system.arms, model.tips):
        X_LinkObject = tip.GetFixedPoseInBodyFrame() @ arm.grasp
        if system.contact == "rigid":
            plant.AddWeldConstraint(tip.body(), X_LinkObject, model.bar, RigidTransform())
        else:  # a point contact holds the grasp point and lets the object turn about it
            X_LinkTip = tip.GetFixedPoseInBodyFrame()
            plant.AddBallConstraint(tip.body(), X_LinkTip.translation(), model.bar,
                                    arm.grasp.inverse().translation())
    plant.Finalize()
    _exclude_collisions(plant, scene_graph)
    planner = builder.AddNamedSystem("planner", CmmsPlanner(scenario, plan=plan))
    limits = plan.problem.torque_limits
    n = limits.size
    saturation = builder.AddNamedSystem("saturation", Saturation(-limits, limits))
    if pd:
        gains = np.full(n, 1.0)
        pid = builder.AddNamedSystem("joint_pd", PidController(
            _arm_state_projection(plant, model), kp * gains, 0 * gains, kd * gains))
        adder = builder.AddNamedSystem("feedforward_plus_pd", Adder(2, n))
        builder.Connect(plant.get_state_output_port(), pid.get_input_port_estimated_state())
        builder.Connect(planner.GetOutputPort("desired_state"), pid.get_input_port_desired_state())
        builder.Connect(pid.get_output_port_control(), adder.get_input_port(0))
        builder.Connect(planner.GetOutputPort("feedforward_torque"), adder.get_input_port(1))
        builder.Connect(adder.get_output_port(), saturation.get_input_port())
    else:
        builder.Connect(planner.GetOutputPort("feedforward_torque"), saturation.get_input_port())
    _connect_actuation(builder, plant, model, saturation)
    # Logged at the plant's period, so that other events (a visualizer's) add no samples
    # between its updates, where its state is held while the plan moves on.
    state_log = builder.AddNamedSystem("state_log", VectorLogSink(plant.num_multibody_states(), time_step))
    builder.Connect(plant.get_state_output_port(), state_log.get_input_port())
    torque_log = builder.AddNamedSystem("torque_log", VectorLogSink(n, time_step))
    builder.Connect(saturation.get_output_port(), torque_log.get_input_port())
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    return Simulation(builder.Build(), plant, model, planner, visualizer, state_log, torque_log)


def _exclude_collisions(plant, scene_graph):
    """No contact between any of the plant's bodies: the plan has none (the arms' collision
    geometry from their models stays registered for the user's own queries)."""
    frames = [plant.GetBodyFrameIdIfExists(BodyIndex(i)) for i in range(plant.num_bodies())]
    everything = GeometrySet([frame for frame in frames if frame is not None])
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(everything))


def _connect_actuation(builder, plant, model, saturation):
    """Torques in the planner's joint order into the plant's actuation input (its actuator order)."""
    order = np.concatenate([model.actuation_indices(k) for k in range(len(model.arms))])
    if np.array_equal(order, np.arange(plant.num_actuated_dofs())):
        builder.Connect(saturation.get_output_port(), plant.get_actuation_input_port())
        return
    permutation = np.zeros((plant.num_actuated_dofs(), order.size))
    permutation[order, np.arange(order.size)] = 1.0
    gain = builder.AddNamedSystem("actuation_order", MatrixGain(permutation))
    builder.Connect(saturation.get_output_port(), gain.get_input_port())
    builder.Connect(gain.get_output_port(), plant.get_actuation_input_port())


_MESHCAT = None


def shared_meshcat():
    """One ``Meshcat`` server per process (each opens a port), emptied for reuse."""
    global _MESHCAT
    if _MESHCAT is None:
        _MESHCAT = Meshcat()
    _MESHCAT.Delete()
    _MESHCAT.DeleteRecording()
    return _MESHCAT


def simulate(plan, html_path=None, hold=DEFAULT_HOLD, meshcat=None, **options):
    """Simulate ``plan`` to its traversal time plus ``hold`` seconds at rest.

    Args:
        plan: a :class:`~cmms_drake.trajectories.Plan`.
        html_path: if given, the Meshcat recording is saved there (``Meshcat.StaticHtml``).
        hold: seconds simulated after the plan ends.
        meshcat: a ``Meshcat`` to use (default: a shared one when recording).
        options: ``time_step``, ``pd``, ``kp``, ``kd`` of :func:`build_simulation`.

    Returns:
        :class:`SimulationResult`.
    """
    _check_simulation(plan, html_path, hold, options)
    if meshcat is None and html_path is not None:
        meshcat = shared_meshcat()
    sim = build_simulation(plan.scenario, plan, meshcat=meshcat, **options)
    simulator = Simulator(sim.diagram)
    context = simulator.get_mutable_context()
    _set_initial_state(sim, plan, sim.plant.GetMyMutableContextFromRoot(context))
    if sim.visualizer is not None:
        sim.visualizer.StartRecording()
    simulator.Initialize()
    simulator.AdvanceTo(plan.traversal_time + hold)
    if sim.visualizer is not None:
        sim.visualizer.StopRecording()
        sim.visualizer.PublishRecording()
        if html_path is not None:
            with open(html_path, "w") as stream:
                stream.write(meshcat.StaticHtml())
    return _result(sim, plan, context, html_path)


def _check_simulation(plan, html_path, hold, options):
    """simulate()'s arguments, checked before anything is simulated (the package's error)."""
    from cmms_drake.trajectories import Plan
    if not isinstance(plan, Plan):
        raise CmmsError(f"simulate needs a cmms_drake Plan, got {type(plan).__name__}")
    if not _is_number(hold) or not 0.0 <= hold <= MAX_HOLD:
        raise CmmsError(f"hold must be >= 0 s and at most {MAX_HOLD:g} s, got {plain(hold)}")
    if not isinstance(options.get("pd", True), (bool, np.bool_)):
        raise CmmsError(f"pd must be True (joint PD on the planned state) or False, got {plain(options['pd'])}")
    unknown = sorted(set(options) - {"time_step", "pd", "kp", "kd"})
    if unknown:
        raise CmmsError(f"unknown simulate option(s) {unknown}; accepted: ['kd', 'kp', 'pd', 'time_step']")
    time_step = options.get("time_step", DEFAULT_TIME_STEP)
    if not _is_number(time_step) or not 0.0 < time_step < np.inf:
        raise CmmsError(f"time_step must be a positive number of seconds, got {plain(time_step)}")
    for name in ("kp", "kd"):
        gain = options.get(name, 0.0)
        if not _is_number(gain) or not 0.0 <= gain < np.inf:
            raise CmmsError(f"{name} must be a finite gain >= 0, got {plain(gain)}")
    if options.get("time_step", DEFAULT_TIME_STEP) > 0.1 * plan.traversal_time:
        raise CmmsError(f"time_step {options['time_step']:g} s is too coarse for a {plan.traversal_time:.3g} s "
                        "plan: it needs at least 10 steps (time_step <= 0.1 x traversal time)")
    if html_path is not None:
        if not isinstance(html_path, (str, os.PathLike)):
            raise CmmsError(f"html_path must be a file path, got {type(html_path).__name__}")
        folder = os.path.dirname(os.path.abspath(html_path))
        if not os.fspath(html_path) or os.path.isdir(html_path) or not os.path.isdir(folder):
            raise CmmsError(f"html_path {os.fspath(html_path)!r} must name a file in an existing folder")


def _is_number(value):
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, float, np.integer, np.floating))


def _set_initial_state(sim, plan, plant_context):
    c = plan.problem.dynamics.evaluate(0.0)
    for arm, instance in enumerate(sim.model.arms):
        rows = c.slices[arm]
        sim.plant.SetPositions(plant_context, instance, c.q[rows])
        sim.plant.SetVelocities(plant_context, instance, c.dq[rows] * plan.sdot[0])
    path = plan.problem.dynamics.pose_path
    sim.plant.SetFloatingBaseBodyPoseInWorldFrame(plant_context, sim.model.bar, path.pose(0.0))
    V = path.evaluate(0.0).V * plan.sdot[0]
    sim.plant.SetFreeBodySpatialVelocity(plant_context, sim.model.bar, SpatialVelocity(V[:3], V[3:]))


def _result(sim, plan, context, html_path):
    states = sim.state_log.FindLog(context)
    torques = sim.torque_log.FindLog(context)
    times = states.sample_times()
    bar_q = sim.model.bar.floating_positions_start()
    simulated = states.data()[bar_q + 4:bar_q + 7].T  # free body q = [quaternion, position]
    planned = plan.problem.dynamics.pose_path.evaluate_many(plan.path_parameter(times)).p
    errors = np.linalg.norm(simulated - planned, axis=1)
    return SimulationResult(times, simulated, planned, torques.data().T, float(errors.max()),
                            float(errors[-1]), html_path)
