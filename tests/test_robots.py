import importlib.metadata
import logging
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from pydrake.geometry import Box, Mesh, Role
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import QuaternionFloatingJoint, RevoluteJoint, SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from cmms_drake import robots
from cmms_drake.errors import CmmsError
from cmms_drake.model import models_directory


def _has_example_robot_data():
    try:
        importlib.metadata.distribution(robots.EXAMPLE_ROBOT_DATA)
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


needs_ur5 = pytest.mark.skipif(not _has_example_robot_data(),
                               reason="example-robot-data is missing: pip install 'cmms_drake[robots]'")
POSE_A = RigidTransform([-0.7, 0.0, 0.0])
POSE_B = RigidTransform(RotationMatrix.MakeZRotation(np.pi), [0.7, 0.0, 0.0])
INERTIAL = '<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'


def _link(name, body=""):
    return f'<link name="{name}">{INERTIAL}{body}</link>'


def _write(tmp_path, file, text):
    path = tmp_path / file
    path.write_text(text)
    return str(path)


def _two_ur5s(plant):
    return (robots.load_arm(plant, robots.ur5_urdf(), "A", POSE_A, robots.ur5_package_paths()),
            robots.load_arm(plant, robots.ur5_urdf(), "B", POSE_B, robots.ur5_package_paths()))


def _urdf_joints():
    return ET.parse(robots.ur5_urdf()).getroot().findall("joint")


def _rpy_xyz(origin):
    """The 4x4 transform of a URDF origin, from its numbers: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    (r, p, y), xyz = (np.array(origin.get(key, "0 0 0").split(), float) for key in ("rpy", "xyz"))
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    transform = np.eye(4)
    transform[:3, :3], transform[:3, 3] = rz @ ry @ rx, xyz
    return transform


def _urdf_zero_pose(base, tip):
    """X_base_tip at q = 0, composed from the URDF's joint origins."""
    by_child = {joint.find("child").get("link"): joint for joint in _urdf_joints()}
    transform, link = np.eye(4), tip
    while link != base:
        joint = by_child[link]
        transform = _rpy_xyz(joint.find("origin")) @ transform
        link = joint.find("parent").get("link")
    return transform


@needs_ur5
def test_two_ur5s_finalize_with_their_bases_at_their_poses():
    plant = MultibodyPlant(0.0)
    arms = _two_ur5s(plant)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    assert plant.num_velocities() == 12 and plant.num_positions() == 12
    for arm, name, pose in zip(arms, "AB", (POSE_A, POSE_B)):
        assert plant.GetModelInstanceName(arm) == name
        assert not plant.HasJointNamed("world_joint", arm)
        X_WB = plant.GetFrameByName("base_link", arm).CalcPoseInWorld(context)
        assert X_WB.IsNearlyEqualTo(pose, 1e-12)


@needs_ur5
def test_ur5_joints_come_in_velocity_order():
    plant = MultibodyPlant(0.0)
    _, arm = _two_ur5s(plant)
    plant.Finalize()
    joints = robots.arm_joints(plant, arm)
    assert [joint.velocity_start() for joint in joints] == list(range(6, 12))
    assert [joint.name() for joint in joints] == [joint.get("name") for joint in _urdf_joints()
                                                   if joint.get("type") == "revolute"]


@needs_ur5
def test_ur5_limits_are_the_urdf_ones():
    plant = MultibodyPlant(0.0)
    _, arm = _two_ur5s(plant)
    limits = robots.joint_limits(plant, arm)  # before Finalize()
    np.testing.assert_array_equal(limits.effort, [150, 150, 150, 28, 28, 28])
    np.testing.assert_array_equal(limits.velocity, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
    urdf = {joint.get("name"): joint.find("limit") for joint in _urdf_joints() if joint.get("type") == "revolute"}
    assert limits.names == tuple(urdf)
    for field, key in (("effort", "effort"), ("velocity", "velocity"), ("position_lower", "lower"),
                       ("position_upper", "upper")):
        np.testing.assert_array_equal(getattr(limits, field), [float(urdf[n].get(key)) for n in limits.names])
    assert np.all(np.isinf(limits.acceleration))


@needs_ur5
def test_ur5_tool0_at_zero_is_the_urdf_geometry():
    plant = MultibodyPlant(0.0)
    _, arm = _two_ur5s(plant)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    X_BT = plant.CalcRelativeTransform(context, plant.GetFrameByName("base_link", arm),
                                       plant.GetFrameByName("tool0", arm))
    np.testing.assert_allclose(X_BT.GetAsMatrix4(), _urdf_zero_pose("base_link", "tool0"), atol=1e-12)
    # x: upper arm + forearm; y: shoulder - elbow offsets + wrist 1 + tool; z: shoulder - wrist 2.
    np.testing.assert_allclose(X_BT.translation(), [0.425 + 0.39225, 0.13585 - 0.1197 + 0.093 + 0.0823,
                                                    0.089159 - 0.09465], atol=1e-9)
    X_WT = plant.GetFrameByName("tool0", arm).CalcPoseInWorld(context)
    np.testing.assert_allclose(X_WT.translation(), POSE_B.multiply(X_BT.translation()), atol=1e-12)


@needs_ur5
def test_ur5_base_frame_may_be_a_frame_welded_to_its_root():
    plant = MultibodyPlant(0.0)
    arm = robots.load_arm(plant, robots.ur5_urdf(), "A", POSE_A, robots.ur5_package_paths(), base_frame="base")
    plant.Finalize()
    context = plant.CreateDefaultContext()
    assert plant.GetFrameByName("base", arm).CalcPoseInWorld(context).IsNearlyEqualTo(POSE_A, 1e-12)
    # The URDF turns "base" by -pi about z from base_link.
    X_WL = plant.GetFrameByName("base_link", arm).CalcPoseInWorld(context)
    np.testing.assert_allclose(X_WL.rotation().matrix(), RotationMatrix.MakeZRotation(np.pi).matrix(), atol=1e-9)


@needs_ur5
def test_ur5_with_scene_graph_has_a_visual_on_every_link_and_box_collisions(caplog):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    with caplog.at_level(logging.WARNING, logger="cmms_drake"):
        arms = _two_ur5s(plant)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    links = [link.get("name") for link in ET.parse(robots.ur5_urdf()).getroot().iter("link")
             if link.find("visual") is not None]
    assert len(links) == 7
    for arm in arms:
        for link in links:
            frame = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(link, arm).index())
            (visual,) = inspector.GetGeometries(frame, Role.kIllustration)
            shape = inspector.GetShape(visual)
            assert isinstance(shape, Mesh) and shape.extension() in robots.VISUAL_MESH_FORMATS
            (collision,) = inspector.GetGeometries(frame, Role.kProximity)
            assert isinstance(inspector.GetShape(collision), Box)
    records = [record.getMessage() for record in caplog.records if record.name == "cmms_drake"]
    assert len(records) == 2 and all("collision base.stl: its bounding box" in r for r in records)
    assert records[0].startswith("arm 'A'") and records[1].startswith("arm 'B'")


def test_arm_joints_follow_the_velocities_not_the_declaration_order(tmp_path):
    declared = (("second", "b", "c"), ("first", "a", "b"))
    chain = "".join(f'<joint name="{joint}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                    '<axis xyz="0 0 1"/></joint>' for joint, parent, child in declared)
    links = "".join(_link(name) for name in "abc")
    model = _write(tmp_path, "chain.urdf", f'<robot name="chain">{links}{chain}</robot>')
    plant = MultibodyPlant(0.0)
    arm = robots.load_arm(plant, model, "probe", RigidTransform())
    assert [joint.name() for joint in robots.arm_joints(plant, arm)] == ["second", "first"]
    plant.Finalize()
    assert [joint.name() for joint in robots.arm_joints(plant, arm)] == ["first", "second"]


def test_planar_arm_loads_from_its_package_url():
    plant = MultibodyPlant(0.0)
    pose = RigidTransform([0.5, 0.0, 0.2])
    arm = robots.load_arm(plant, "package://cmms_drake/planar_3r_arm.sdf", "left", pose,
                          {"cmms_drake": models_directory()}, base_frame="base")
    limits = robots.joint_limits(plant, arm)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    assert plant.num_velocities() == 3 and plant.GetModelInstanceName(arm) == "left"
    assert plant.GetFrameByName("base", arm).CalcPoseInWorld(context).IsNearlyEqualTo(pose, 1e-12)
    assert [joint.name() for joint in robots.arm_joints(plant, arm)] == ["joint1", "joint2", "joint3"]
    np.testing.assert_array_equal(limits.effort, [100, 80, 50])


def test_two_arms_from_one_sdf_coexist():
    plant = MultibodyPlant(0.0)
    for name in ("left", "right"):
        robots.load_arm(plant, "package://cmms_drake/planar_3r_arm.sdf", name, RigidTransform(),
                        {"cmms_drake": models_directory()}, base_frame="base")
    plant.Finalize()
    assert plant.num_velocities() == 6


def test_a_package_already_known_at_the_same_path_is_accepted():
    drake = Parser(MultibodyPlant(0.0)).package_map().GetPath("drake")
    plant = MultibodyPlant(0.0)
    robots.load_arm(plant, "package://cmms_drake/planar_3r_arm.sdf", "left", RigidTransform(),
                    {"cmms_drake": models_directory(), "drake": drake + "/"}, base_frame="base")
    assert plant.HasModelInstanceNamed("left")


BAD_MODELS = {
    "loose.urdf": f'<robot name="r">{_link("a")}{_link("b")}</robot>',
    "floating.urdf": f'<robot name="r">{_link("a")}{_link("b")}<joint name="free" type="floating">'
                     '<parent link="a"/><child link="b"/></joint></robot>',
    "hinged.urdf": f'<robot name="r"><link name="world"/>{_link("a")}<joint name="hinge" type="revolute">'
                   '<parent link="world"/><child link="a"/><axis xyz="0 0 1"/></joint></robot>',
    "two.sdf": '<sdf version="1.9"><world name="w"><model name="m1"><link name="l"/></model>'
               '<model name="m2"><link name="l"/></model></world></sdf>',
    "arm.sdf": '<sdf version="1.9"><model name="m"><link name="l"/></model></sdf>',
}


@pytest.mark.parametrize("file, options, message", [
    ("missing.urdf", {}, "model file .*missing.urdf' does not exist"),
    ("package://nowhere/arm.sdf", {}, "cannot resolve its model .*unknown package 'nowhere'"),
    ("arm.sdf", {"package_paths": {"drake": "."}}, "package 'drake' is already at"),
    ("arm.sdf", {"package_paths": {"mine": "/no/such/dir"}}, "directory '/no/such/dir' does not exist"),
    ("arm.sdf", {"base_frame": "tip"}, "no frame named 'tip'.*'l'"),
    ("arm.sdf", {"base_pose": [0, 0, 0]}, "base_pose must be a RigidTransform"),
    ("two.sdf", {}, "gives 2 models, not one"),
    ("loose.urdf", {}, r"2 root bodies \(\['a', 'b'\]\); give its base_frame"),
    ("loose.urdf", {"base_frame": "a"}, r"bodies \['b'\] are not joined to its base frame 'a'"),
    ("floating.urdf", {"base_frame": "a"}, r"bodies \['b'\] are not joined"),
    ("hinged.urdf", {}, r"joint 'hinge' \(revolute\) joins it to the world"),
])
def test_bad_arms_are_refused_by_name_and_leave_the_plant_alone(tmp_path, file, options, message):
    for name, text in BAD_MODELS.items():
        _write(tmp_path, name, text)
    model = file if "://" in file else str(tmp_path / file)
    plant = MultibodyPlant(0.0)
    options = {"base_pose": RigidTransform(), **options}
    with pytest.raises(CmmsError, match=f"^arm 'probe': .*{message}"):
        robots.load_arm(plant, model, "probe", **options)
    assert plant.num_model_instances() == 2 and plant.num_bodies() == 1


def test_an_arm_name_already_in_the_plant_is_refused(tmp_path):
    model = _write(tmp_path, "arm.sdf", BAD_MODELS["arm.sdf"])
    plant = MultibodyPlant(0.0)
    robots.load_arm(plant, model, "probe", RigidTransform())
    with pytest.raises(CmmsError, match="^arm 'probe': the plant already has a model instance named 'probe'"):
        robots.load_arm(plant, model, "probe", RigidTransform())


def test_arm_joints_refuses_a_floating_joint_inside_an_arm():
    plant = MultibodyPlant(0.0)
    arm = plant.AddModelInstance("probe")
    inertia = SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1)
    a, b, c = (plant.AddRigidBody(name, arm, inertia) for name in "abc")
    plant.AddJoint(RevoluteJoint("hinge", a.body_frame(), b.body_frame(), [0, 0, 1]))
    plant.AddJoint(QuaternionFloatingJoint("free", b.body_frame(), c.body_frame()))
    plant.WeldFrames(plant.world_frame(), a.body_frame())
    plant.Finalize()
    with pytest.raises(CmmsError, match="arm 'probe': joint 'free' .* 7 positions but 6 velocities"):
        robots.arm_joints(plant, arm)


def _stl(vertices, binary):
    """An STL of one triangle fan over ``vertices`` (k, 3)."""
    triangles = [(vertices[0], vertices[k], vertices[k + 1]) for k in range(1, len(vertices) - 1)]
    if binary:
        records = np.zeros(len(triangles), np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
        records["v"] = triangles
        return b"\0" * 80 + len(triangles).to_bytes(4, "little") + records.tobytes()
    facets = "".join("facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {x} {y} {z}\n" for x, y, z in t)
                     + "endloop\nendfacet\n" for t in triangles)
    return f"solid box\n{facets}endsolid box\n".encode()


STL_URDF = (f'<robot name="probe"><link name="base">{INERTIAL}'
            '<visual><origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/>'
            '<geometry><mesh filename="box.stl" scale="2 2 2"/></geometry></visual>'
            '<visual><geometry><mesh filename="keep.obj"/></geometry></visual>'
            '<collision><geometry><mesh filename="shape.ply"/></geometry></collision></link></robot>')
STL_SDF = ('<sdf version="1.9"><model name="probe"><link name="base">'
           '<visual name="box"><pose degrees="true">1 0 0 0 0 90</pose>'
           '<geometry><mesh><uri>box.stl</uri><scale>2 2 2</scale></mesh></geometry></visual>'
           '<visual name="keep"><geometry><mesh><uri>keep.obj</uri></mesh></geometry></visual>'
           '<collision name="shape"><geometry><mesh><uri>shape.ply</uri></mesh></geometry></collision>'
           '</link></model></sdf>')


@pytest.mark.parametrize("file, text, binary", [("probe.urdf", STL_URDF, True), ("probe.sdf", STL_SDF, False)])
def test_unusable_meshes_become_bounding_boxes_or_are_dropped(tmp_path, caplog, file, text, binary):
    corners = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.2, 0], [0.1, 0.2, 0.3], [0, 0, 0.3]])
    (tmp_path / "box.stl").write_bytes(_stl(corners, binary))
    _write(tmp_path, "keep.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    with caplog.at_level(logging.WARNING, logger="cmms_drake"):
        arm = robots.load_arm(plant, _write(tmp_path, file, text), "probe", RigidTransform())
    inspector = scene_graph.model_inspector()
    frame = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName("base", arm).index())
    assert inspector.GetGeometries(frame, Role.kProximity) == []
    shapes = {type(inspector.GetShape(g)): g for g in inspector.GetGeometries(frame, Role.kIllustration)}
    assert set(shapes) == {Box, Mesh}
    assert inspector.GetShape(shapes[Mesh]).source().path() == tmp_path / "keep.obj"
    box = inspector.GetShape(shapes[Box])
    np.testing.assert_allclose([box.width(), box.depth(), box.height()], [0.2, 0.4, 0.6], atol=1e-6)
    # The box's centre, (0.1, 0.2, 0.3) in the mesh's frame, turned by pi/2 about z from (1, 0, 0).
    np.testing.assert_allclose(inspector.GetPoseInFrame(shapes[Box]).translation(), [0.8, 0.1, 0.3], atol=1e-6)
    (record,) = [r.getMessage() for r in caplog.records if r.name == "cmms_drake"]
    assert record.startswith("arm 'probe': Drake cannot use 2 meshes")
    assert "visual box.stl: its bounding box (link base)" in record and "collision shape.ply: dropped" in record


def test_usable_meshes_load_without_a_warning(tmp_path, caplog):
    _write(tmp_path, "keep.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    model = _write(tmp_path, "probe.urdf", f'<robot name="probe"><link name="base">{INERTIAL}<collision><geometry>'
                                           '<mesh filename="keep.obj"/></geometry></collision></link></robot>')
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    with caplog.at_level(logging.WARNING, logger="cmms_drake"):
        robots.load_arm(plant, model, "probe", RigidTransform())
    assert scene_graph.model_inspector().num_geometries() == 1
    assert not [r for r in caplog.records if r.name == "cmms_drake"]


@needs_ur5
def test_example_robot_data_paths():
    directory = robots.example_robot_data_directory()
    assert robots.ur5_urdf().startswith(directory) and robots.ur5_urdf().endswith("ur5_robot.urdf")
    assert robots.ur5_package_paths() == {"example-robot-data": directory}


def test_missing_example_robot_data_says_which_extra(monkeypatch):
    def absent(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", absent)
    robots.example_robot_data_directory.cache_clear()  # (found once per process)
    with pytest.raises(robots.MissingExtraError, match=r"pip install 'cmms_drake\[robots\]'"):
        robots.ur5_urdf()
    assert issubclass(robots.MissingExtraError, CmmsError)


def test_a_changed_model_file_is_read_again(tmp_path):
    file = tmp_path / "arm.urdf"

    def tip_mass(mass):  # the same size of file each time: its modification time tells the versions
        file.write_text(f'<robot name="arm"><link name="base"/><link name="tip"><inertial><mass value="{mass}"/>'
                        '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
                        '<joint name="j" type="revolute"><parent link="base"/><child link="tip"/>'
                        '<axis xyz="0 0 1"/></joint></robot>')
        os.utime(file, ns=(int(mass * 1e9), int(mass * 1e9)))
        plant = MultibodyPlant(0.0)
        arm = robots.load_arm(plant, str(file), "A", RigidTransform())
        return plant.GetBodyByName("tip", arm).default_mass()

    assert tip_mass(2.0) == 2.0
    assert tip_mass(3.0) == 3.0
