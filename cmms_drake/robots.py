"""Arms from URDF or SDF models, welded to the world at their base poses.

:func:`load_arm` parses one arm into a plant that is not yet finalized: it
replaces a weld to the world inside the model (URDF ``world`` links) by a weld
of the arm's base frame at the pose asked for, and renames the model instance,
so several arms from one file coexist. :func:`arm_joints` and
:func:`joint_limits` read an arm's joints and their limits back.

Meshes: with a SceneGraph, Drake 1.51 registers proximity (collision) meshes
only from ``.obj``, ``.vtk`` and ``.gltf`` files (their convex hull; an
``.stl`` throws), and its Meshcat shows visual meshes only from ``.obj``,
``.gltf`` and ``.dae`` files (others are skipped with a warning). A mesh of
another format in one of these roles is replaced by its bounding box when it
is an ``.stl`` file, or dropped otherwise; one warning on the ``cmms_drake``
logger per arm says which.

The UR5 of the ``example-robot-data`` package (``pip install
'cmms_drake[robots]'``): :func:`ur5_urdf`, :func:`ur5_package_paths`.
"""

import functools
import importlib.metadata
import logging
import os
import threading
from typing import NamedTuple
import xml.etree.ElementTree as ET

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, WeldJoint

from cmms_drake.errors import CmmsError, plain

logger = logging.getLogger("cmms_drake")

#: Mesh formats Drake 1.51's Meshcat shows (visual role).
VISUAL_MESH_FORMATS = (".obj", ".gltf", ".dae")
#: Mesh formats Drake 1.51's SceneGraph accepts as proximity (collision) geometry.
PROXIMITY_MESH_FORMATS = (".obj", ".vtk", ".gltf")
EXAMPLE_ROBOT_DATA = "example-robot-data"


class MissingExtraError(CmmsError):
    """An optional dependency of cmms_drake is not installed (the message says how to get it)."""


@functools.lru_cache(maxsize=1)
def example_robot_data_directory():
    """The ``share/example-robot-data`` directory of the installed ``example-robot-data``
    distribution (a cmeel package); it holds ``robots/<robot>_description/...`` (found once per
    process: reading the distribution's file list takes tens of milliseconds).

    Raises:
        MissingExtraError: the distribution is not installed (or has no such directory).
    """
    try:
        distribution = importlib.metadata.distribution(EXAMPLE_ROBOT_DATA)
    except importlib.metadata.PackageNotFoundError:
        raise MissingExtraError(f"the {EXAMPLE_ROBOT_DATA} package is not installed: "
                                "pip install 'cmms_drake[robots]'") from None
    for file in distribution.files or ():
        if file.parts[-3:] == ("share", EXAMPLE_ROBOT_DATA, "package.xml"):
            return os.path.dirname(str(distribution.locate_file(file)))
    raise MissingExtraError(f"{EXAMPLE_ROBOT_DATA} {distribution.version} has no "
                            f"share/{EXAMPLE_ROBOT_DATA}/package.xml: pip install 'cmms_drake[robots]'")


def ur5_urdf():
    """Path of the UR5's URDF in ``example-robot-data`` (its meshes need :func:`ur5_package_paths`).

    Its base frame is ``base_link``, its end-effector frame ``tool0``.
    """
    path = os.path.join(example_robot_data_directory(), "robots", "ur_description", "urdf",
                        "ur5_robot.urdf")
    if not os.path.isfile(path):
        raise MissingExtraError(f"{EXAMPLE_ROBOT_DATA} has no UR5 URDF at {path}: "
                                "pip install 'cmms_drake[robots]'")
    return path


def ur5_package_paths():
    """{package name: directory} for the UR5's mesh URIs (``package://example-robot-data/robots/...``)."""
    return {EXAMPLE_ROBOT_DATA: example_robot_data_directory()}


def load_arm(plant, model, name, base_pose, package_paths=None, base_frame=None, trial=True):
    """Parse one arm into ``plant`` (not yet finalized) and weld its base to the world.

    Args:
        plant: a MultibodyPlant, with or without a SceneGraph.
        model: the arm's model: an SDF or URDF file path, or a ``package://`` URL.
        name: the arm's name: the name of its model instance, and named in errors.
        base_pose: X_WB, a RigidTransform (m): where ``base_frame`` is welded in the world.
        package_paths: {package name: directory} the model's ``package://`` URIs need.
        base_frame: name of the model's frame welded at ``base_pose``. Default: the body
            the model welds to the world itself (that weld is removed), else the model's
            root body (the one that is no joint's child).
        trial: parse into a scratch plant first, so that bad input leaves ``plant``
            untouched (False: parse once, for a plant that is discarded on error anyway).

    Returns:
        The arm's ModelInstanceIndex. With a SceneGraph, meshes Drake cannot use are
        replaced (see the module's docstring). Bad inputs are found before ``plant`` is
        touched, but for errors Drake finds registering geometry (e.g. a missing mesh).

    Raises:
        CmmsError: naming the arm and the problem: a missing model file or package, a
            conflicting package path, a file that does not give exactly one model, an
            unknown base frame or no single default one, a joint (not a weld) to the world
            in the model, bodies not joined to the base (Drake parses a URDF ``floating``
            joint as no joint: its child is free).
    """
    if not isinstance(base_pose, RigidTransform):
        raise CmmsError(f"arm {name!r}: base_pose must be a RigidTransform, got {plain(base_pose)}")
    if plant.HasModelInstanceNamed(name):
        raise CmmsError(f"arm {name!r}: the plant already has a model instance named {name!r}")
    if callable(model):
        return _added(plant, model, name, base_pose, base_frame)
    scratch = MultibodyPlant(0.0)  # the Parser does not keep its plant alive
    parser = _parser(scratch, name, package_paths)
    path = _model_path(parser.package_map(), model, name)
    text = _remembered_model_text(path, parser.package_map(), name, plant.geometry_source_is_registered(),
                                  package_paths)
    if trial:
        _attach(parser, path, text, name, base_pose, base_frame)  # a dry run: its errors leave `plant` untouched
    return _attach(_parser(plant, name, package_paths), path, text, name, base_pose, base_frame)


def _added(plant, add, name, base_pose, base_frame):
    """An arm that a user's function adds to ``plant`` (``add(plant) -> ModelInstanceIndex``)."""
    try:
        instance = add(plant)
    except CmmsError:
        raise
    except Exception as error:  # the user's code: its failure is named, with its cause
        raise CmmsError(f"arm {name!r}: its model function failed: {type(error).__name__}: {error}") from error
    if not isinstance(instance, ModelInstanceIndex) or not plant.HasModelInstanceNamed(
            plant.GetModelInstanceName(instance)):
        raise CmmsError(f"arm {name!r}: its model function must return the ModelInstanceIndex it added, "
                        f"got {plain(instance)}")
    return place_arm(plant, instance, name, base_pose, base_frame)


def arm_joints(plant, instance):
    """The joints of model instance ``instance`` with one or more DoF: in the order of their
    velocities once the plant is finalized (before, in the order the model declares them).

    Raises:
        CmmsError: a joint whose numbers of positions and velocities differ (a quaternion
            floating joint, ...).
    """
    joints = [plant.get_joint(index) for index in plant.GetJointIndices(instance)]
    for joint in joints:
        _check_joint(plant, instance, joint)
    moving = [joint for joint in joints if joint.num_velocities() > 0]
    return sorted(moving, key=lambda joint: joint.velocity_start()) if plant.is_finalized() else moving


class ArmLimits(NamedTuple):
    """The limits a model gives an arm's actuated joints, each shape (n,), in actuator order.

    Attributes:
        names: the joints' names, (n,).
        effort: actuator effort limits, N m (or N); inf where the model gives none.
        velocity: upper velocity limits, rad/s (or m/s); inf where none.
        acceleration: upper acceleration limits, rad/s^2 (or m/s^2); inf where none.
        position_lower, position_upper: position limits, rad (or m); -inf / inf where none.
    """

    names: tuple
    effort: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    position_lower: np.ndarray
    position_upper: np.ndarray


def joint_limits(plant, instance):
    """The :class:`ArmLimits` of model instance ``instance``'s actuated joints (one DoF each),
    finalized plant or not."""
    # GetJointActuatorIndices(instance) is empty until Finalize() in Drake 1.51.
    actuators = [plant.get_joint_actuator(index) for index in plant.GetJointActuatorIndices()
                 if plant.get_joint_actuator(index).model_instance() == instance]
    joints = [actuator.joint() for actuator in actuators]

    def first(read):
        return np.array([float(read(joint)[0]) for joint in joints])

    return ArmLimits(tuple(joint.name() for joint in joints),
                     np.array([actuator.effort_limit() for actuator in actuators]),
                     first(lambda joint: joint.velocity_upper_limits()),
                     first(lambda joint: joint.acceleration_upper_limits()),
                     first(lambda joint: joint.position_lower_limits()),
                     first(lambda joint: joint.position_upper_limits()))


def _check_joint(plant, instance, joint):
    if joint.num_positions() != joint.num_velocities():
        raise CmmsError(f"arm {plant.GetModelInstanceName(instance)!r}: joint {joint.name()!r} "
                        f"({joint.type_name()}) has {joint.num_positions()} positions but "
                        f"{joint.num_velocities()} velocities; an arm's joints need as many of each")


def _parser(plant, name, package_paths):
    """A Parser into ``plant`` whose models are named ``name::<model>``, knowing ``package_paths``."""
    parser = Parser(plant, model_name_prefix=name)
    packages = parser.package_map()
    for package, directory in _package_key(package_paths):
        _check_package_directory(name, package, directory)
        if not packages.Contains(package):
            packages.Add(package, directory)
        elif os.path.realpath(packages.GetPath(package)) != os.path.realpath(directory):
            raise CmmsError(f"arm {name!r}: package {package!r} is already at "
                            f"{packages.GetPath(package)!r}, not {directory!r}")
    return parser


def _package_key(package_paths):
    """``package_paths`` ({package name: directory}, or None) as sorted (name, directory) pairs."""
    return tuple(sorted((str(package), os.fspath(directory)) for package, directory in (package_paths or {}).items()))


def _check_package_directory(name, package, directory):
    if not os.path.isdir(directory):
        raise CmmsError(f"arm {name!r}: package {package!r}'s directory {directory!r} does not exist")


def _file_version(path, name):
    """A model file's (path, modification time in ns, size): a file rewritten is a new version."""
    try:
        stat = os.stat(path)
    except OSError:
        raise _no_file(name, path) from None
    return path, stat.st_mtime_ns, stat.st_size


def _model_path(packages, model, name):
    """The file of ``model`` (a path or a package:// URL), which must exist."""
    _check_model(model, name)
    try:
        path = packages.ResolveUrl(model) if "://" in model else os.path.abspath(model)
    except RuntimeError as error:
        raise CmmsError(f"arm {name!r}: cannot resolve its model {model!r}: {error}") from None
    if not os.path.isfile(path):
        raise _no_file(name, path)
    return path


def _check_model(model, name):
    if not isinstance(model, str) or not model:
        raise CmmsError(f"arm {name!r}: the model must be a file path or package:// URL, got {plain(model)}")


def _no_file(name, path):
    return CmmsError(f"arm {name!r}: its model file {path!r} does not exist")


def _attach(parser, path, text, name, base_pose, base_frame):
    """Parse the arm with ``parser`` (``text``, if not None, is the file's replacement) and
    weld its base; returns its ModelInstanceIndex."""
    plant = parser.plant()
    try:
        instances = (parser.AddModels(path) if text is None
                     else parser.AddModelsFromString(text, os.path.splitext(path)[1][1:]))
    except RuntimeError as error:
        raise CmmsError(f"arm {name!r}: Drake cannot parse its model {path!r}: {error}") from None
    if len(instances) != 1:
        raise CmmsError(f"arm {name!r}: its model {path!r} gives {len(instances)} models, not one")
    (instance,) = instances
    return place_arm(plant, instance, name, base_pose, base_frame)


def place_arm(plant, instance, name, base_pose, base_frame=None):
    """Name a model instance of ``plant`` (not yet finalized) ``name`` and weld its base to the
    world at ``base_pose``, replacing a weld of its own to the world; returns ``instance``.
    ``base_frame`` as for :func:`load_arm`."""
    plant.RenameModelInstance(instance, name)
    welded = _remove_world_welds(plant, instance, name)
    frame = _base_frame(plant, instance, name, base_frame, welded)
    _check_tree(plant, instance, frame, name)
    plant.WeldFrames(plant.world_frame(), frame, base_pose)
    return instance


def _remove_world_welds(plant, instance, name):
    """Remove the model's welds to the world; returns the bodies they held."""
    world = plant.world_body().index()
    welded = []
    for joint in [plant.get_joint(index) for index in plant.GetJointIndices(instance)]:
        if world not in (joint.parent_body().index(), joint.child_body().index()):
            continue
        if joint.type_name() != WeldJoint.kTypeName:
            raise CmmsError(f"arm {name!r}: its joint {joint.name()!r} ({joint.type_name()}) joins it to "
                            "the world; only a fixed (weld) base can be placed at base_pose")
        welded.append(joint.child_body() if joint.parent_body().index() == world else joint.parent_body())
        plant.RemoveJoint(joint)
    return welded


def _base_frame(plant, instance, name, base_frame, welded):
    if base_frame is not None:
        if not plant.HasFrameNamed(base_frame, instance):
            frames = sorted(plant.get_frame(index).name() for index in plant.GetFrameIndices(instance))
            raise CmmsError(f"arm {name!r}: its model has no frame named {base_frame!r}; it has {frames}")
        return plant.GetFrameByName(base_frame, instance)
    children = {plant.get_joint(index).child_body().index() for index in plant.GetJointIndices(instance)}
    bases = welded or [plant.get_body(index) for index in plant.GetBodyIndices(instance) if index not in children]
    if len(bases) != 1:
        kind = "bodies welded to the world" if welded else "root bodies"
        raise CmmsError(f"arm {name!r}: its model has {len(bases)} {kind} "
                        f"({[body.name() for body in bases]}); give its base_frame")
    return bases[0].body_frame()


def _check_tree(plant, instance, frame, name):
    """Every body of the arm must be joined to its base frame's body (none may float)."""
    links = [(plant.get_joint(index).parent_body().index(), plant.get_joint(index).child_body().index())
             for index in plant.GetJointIndices(instance)]
    reached = {frame.body().index()}
    while True:
        grown = reached | {body for pair in links if reached.intersection(pair) for body in pair}
        if grown == reached:
            break
        reached = grown
    loose = [plant.get_body(index).name() for index in plant.GetBodyIndices(instance) if index not in reached]
    if loose:
        raise CmmsError(f"arm {name!r}: bodies {loose} are not joined to its base frame "
                        f"{frame.name()!r} and would float")


def model_version(model, name, package_paths=None):
    """What identifies arm ``name``'s model file ``model`` (a path or package:// URL) as
    :func:`load_arm` would parse it now: the file's resolved path, modification time and size
    (a file rewritten within the process is a new version).

    Raises:
        CmmsError: as :func:`load_arm` for a missing model file or package, or a model that is
            not a path or URL.
    """
    _check_model(model, name)
    paths = _package_key(package_paths)
    for package, directory in paths:
        _check_package_directory(name, package, directory)
    path = _resolved_url(model, name, paths) if "://" in model else os.path.abspath(model)  # (abspath: of now)
    return _file_version(path, name)


@functools.lru_cache(maxsize=256)
def _resolved_url(model, name, package_paths):
    """The file of the package:// URL ``model`` as :func:`load_arm` resolves it (cached per URL
    and packages)."""
    scratch = MultibodyPlant(0.0)  # the Parser does not keep its plant alive
    return _model_path(_parser(scratch, name, dict(package_paths)).package_map(), model, name)


_TEXTS, _TEXTS_LOCK = {}, threading.Lock()


def _remembered_model_text(path, packages, name, geometry, package_paths):
    """The text of :func:`_model_text`, made once per version of the file (its path, size and
    modification time), ``geometry`` and ``package_paths``, its notes logged at every load: a
    sweep over many scenarios reads its arms' files once (a mesh file changed within the
    process is not seen)."""
    key = (*_file_version(path, name), bool(geometry), _package_key(package_paths))
    with _TEXTS_LOCK:
        if key not in _TEXTS:
            _TEXTS[key] = _model_text(path, packages, name, geometry)
        text, notes = _TEXTS[key]
    if notes:
        logger.warning("arm %r: Drake cannot use %d meshes of %s in their roles; replaced: %s",
                       name, len(notes), path, "; ".join(notes))
    return text


def _model_text(path, packages, name, geometry):
    """The URDF/SDF text of ``path`` with relative URIs made file:// URLs and, with
    ``geometry``, every mesh Drake cannot use in its role replaced by its bounding box (.stl)
    or dropped, and the notes of what was replaced (for a warning on ``cmms_drake``); None for
    the text if the file is neither URDF nor SDF. Drake parses a model from text about fifty
    times faster than from its file (whose parse resolves the file's context anew each time:
    about 25 ms for the paper's arm)."""
    meshes = {".urdf": _UrdfMeshes, ".sdf": _SdfMeshes}.get(os.path.splitext(path)[1].lower())
    if meshes is None:
        return None, []
    try:
        for _, (prefix, uri) in ET.iterparse(path, events=("start-ns",)):
            ET.register_namespace(prefix, uri)  # keep drake:... tags as they are spelled
        root = ET.parse(path).getroot()
        directory = os.path.dirname(path)
        notes = [f"{role} {note} (link {link.get('name')})"
                 for link in root.iter("link")
                 for role, usable in (("visual", VISUAL_MESH_FORMATS), ("collision", PROXIMITY_MESH_FORMATS))
                 for element in (link.findall(role) if geometry else ())
                 for note in [_replace_mesh(meshes, link, element, usable, directory, packages)] if note]
    except (OSError, RuntimeError, ET.ParseError, ValueError) as error:
        raise CmmsError(f"arm {name!r}: cannot read the meshes of its model {path!r}: {error}") from None
    meshes.make_uris_absolute(root, directory)
    return ET.tostring(root, encoding="unicode"), notes


def _replace_mesh(meshes, link, element, usable, directory, packages):
    """Replace the mesh of ``element`` (a visual or collision) if its format is not in
    ``usable``; returns what was done, or None."""
    mesh = element.find("geometry/mesh")
    if mesh is None:
        return None
    uri = meshes.uri(mesh)
    if os.path.splitext(uri)[1].lower() in usable:
        return None
    file = packages.ResolveUrl(uri) if "://" in uri else os.path.join(directory, uri)
    if not file.lower().endswith(".stl"):
        link.remove(element)
        return f"{os.path.basename(uri)}: dropped"
    vertices = _stl_vertices(file) * meshes.scale(mesh)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    geometry = element.find("geometry")
    geometry.remove(mesh)
    geometry.append(meshes.box(high - low))
    meshes.shift(element, (low + high) / 2)
    return f"{os.path.basename(uri)}: its bounding box"


def _stl_vertices(file):
    """The vertices of an STL file (binary or ASCII), shape (3 * triangles, 3), in its units."""
    with open(file, "rb") as stream:
        data = stream.read()
    if len(data) >= 84 and len(data) == 84 + 50 * int.from_bytes(data[80:84], "little"):
        triangle = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
        return np.frombuffer(data, triangle, offset=84)["vertices"].reshape(-1, 3).astype(float)
    words = data.decode("ascii", errors="replace").split()
    vertices = np.array([words[k + 1:k + 4] for k, word in enumerate(words) if word == "vertex"], dtype=float)
    if vertices.size == 0:
        raise ValueError(f"{file} has no triangles")
    return vertices


def _numbers(text):
    return np.array(text.split(), dtype=float)


def _text(values):
    return " ".join(repr(float(value)) for value in values)


class _UrdfMeshes:
    """URDF spellings of a mesh's file, scale, a box and a geometry's origin."""

    @staticmethod
    def uri(mesh):
        return mesh.get("filename", "")

    @staticmethod
    def scale(mesh):
        return _numbers(mesh.get("scale", "1 1 1"))

    @staticmethod
    def box(size):
        return ET.Element("box", size=_text(size))

    @staticmethod
    def shift(element, offset):
        """Move ``element``'s geometry by ``offset`` (3,), m, along its own axes."""
        origin = element.find("origin")
        if origin is None:
            origin = ET.SubElement(element, "origin")
        rotation = RollPitchYaw(_numbers(origin.get("rpy", "0 0 0"))).ToRotationMatrix()
        origin.set("xyz", _text(_numbers(origin.get("xyz", "0 0 0")) + rotation.multiply(offset)))

    @staticmethod
    def make_uris_absolute(root, directory):
        for mesh in root.iter("mesh"):
            mesh.set("filename", _absolute(mesh.get("filename", ""), directory))


class _SdfMeshes:
    """SDFormat spellings of a mesh's file, scale, a box and a geometry's pose."""

    @staticmethod
    def uri(mesh):
        return mesh.findtext("uri", "").strip()

    @staticmethod
    def scale(mesh):
        return _numbers(mesh.findtext("scale", "1 1 1"))

    @staticmethod
    def box(size):
        box = ET.Element("box")
        ET.SubElement(box, "size").text = _text(size)
        return box

    @staticmethod
    def shift(element, offset):
        """Move ``element``'s geometry by ``offset`` (3,), m, along its own axes."""
        pose = element.find("pose")
        if pose is None:
            pose = ET.SubElement(element, "pose")
        values = _numbers(pose.text or "0 0 0 0 0 0")
        if pose.get("rotation_format") == "quat_xyzw":
            x, y, z, w = values[3:7] / np.linalg.norm(values[3:7])
            rotation = RotationMatrix(Quaternion(w=w, x=x, y=y, z=z))
        else:
            rotation = RollPitchYaw(np.radians(values[3:6]) if pose.get("degrees") == "true"
                                    else values[3:6]).ToRotationMatrix()
        values[:3] += rotation.multiply(offset)
        pose.text = _text(values)

    @staticmethod
    def make_uris_absolute(root, directory):
        for uri in root.iter("uri"):
            uri.text = _absolute(uri.text.strip(), directory)


def _absolute(uri, directory):
    return uri if "://" in uri else "file://" + os.path.join(directory, uri)
