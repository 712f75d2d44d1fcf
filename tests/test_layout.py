"""Plant layouts: planning a system whose layout is remembered builds no plant, and plans as
from its own plant; what tells layouts apart; the plant built later is checked against it."""

import dataclasses
import os
import threading

import numpy as np
import pytest

import cmms_drake
from cmms_drake import CmmsError, CmmsProblem, PathDynamics, build_plant, check_plan, paper_scenario
from cmms_drake import layout
from cmms_drake.examples import three_planar_arms
from cmms_drake.layout import PlantLayout, built_plant, clear_layouts, layout_key, plant_layout
from cmms_drake.model import ARM_URL
from cmms_drake.planning import plan as unchecked_plan  # (not the tests' checked plan(): it builds the plant)
from test_symbolic_dynamics import spatial_arm_file, spatial_system



@pytest.fixture
def builds(monkeypatch):
    """The systems whose plant the layouts build, in order."""
    built = []

    def counted(system, *args, **options):
        built.append(system)
        return build_plant(system, *args, **options)

    monkeypatch.setattr(layout, "build_plant", counted)
    return built


def test_a_new_payload_is_planned_without_a_plant_as_from_its_own(builds):
    clear_layouts()
    CmmsProblem(paper_scenario("5.1"))
    assert len(builds) == 1  # its layout read from its plant
    heavier = CmmsProblem(paper_scenario("5.1", object_mass=2.7))
    planned = unchecked_plan(heavier.scenario, "lpp", problem=heavier)
    assert len(builds) == 1 and heavier.dynamics._model is None
    # the same plan as from a layout read from this system's own plant
    clear_layouts()
    own = CmmsProblem(paper_scenario("5.1", object_mass=2.7))
    assert len(builds) == 2
    again = unchecked_plan(own.scenario, "lpp", problem=own)
    assert again.traversal_time == planned.traversal_time
    np.testing.assert_array_equal(again.sdot, planned.sdot)
    assert planned.traversal_time != unchecked_plan(paper_scenario("5.1"), "lpp").traversal_time  # the mass counts
    # the plant built on first use holds the plan within its limits by inverse dynamics
    check = check_plan(planned, 10)
    assert len(builds) == 3 and heavier.dynamics.plant is heavier.dynamics.model.plant
    assert check.torque_ratio <= 1.011
    assert PlantLayout.of(heavier.dynamics.model, heavier.system) == heavier.dynamics.layout


def test_layouts_tell_apart_what_places_the_joints(tmp_path):
    system = paper_scenario("5.1").to_system()
    arm = system.arms[0]
    key = layout_key(system)
    assert layout_key(paper_scenario("5.3", object_mass=3.0, path_end=(0.6, 1.3)).to_system()) == key
    others = [dataclasses.replace(arm, base_pose=arm.base_pose.multiply(cmms_drake.model.plane_to_world((0.1, 0.0)))),
              dataclasses.replace(arm, name="left"), dataclasses.replace(arm, end_effector_frame="link3"),
              dataclasses.replace(arm, effort_limits=cmms_drake.FROM_MODEL)]
    for other in others:
        assert layout_key(dataclasses.replace(system, arms=(other, system.arms[1]))) != key
    renamed = dataclasses.replace(system, object=dataclasses.replace(system.object, name="box"))
    assert layout_key(renamed) != key
    assert layout_key(three_planar_arms()) != key


def test_a_rewritten_model_file_is_a_new_layout(tmp_path, builds):
    system = spatial_system(tmp_path)
    first, model = plant_layout(system)
    assert model is not None and plant_layout(system) == (first, None)
    path = spatial_arm_file(tmp_path, mass_scale=1.0)
    text = open(path).read()
    with open(path, "w") as file:  # heavier links, the same file
        file.write(text.replace("<mass>1.75</mass>", "<mass>2.75</mass>"))
    stat = os.stat(path)
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    second, model = plant_layout(system)
    assert model is not None and second != first
    assert second.arms[0].structure != first.arms[0].structure


def test_arms_of_model_functions_are_not_remembered(builds):
    system = paper_scenario("5.1").to_system()

    def add(plant):
        return cmms_drake.robots.load_arm(plant, ARM_URL, "added", cmms_drake.model.plane_to_world((0.0, 0.0)),
                                          package_paths={"cmms_drake": cmms_drake.model.models_directory()})

    made = dataclasses.replace(system, arms=(dataclasses.replace(system.arms[0], model=add), system.arms[1]))
    assert layout_key(made) is None
    assert plant_layout(made)[1] is not None and plant_layout(made)[1] is not None
    assert len(builds) == 2


def test_a_plant_of_another_layout_is_refused():
    three = plant_layout(three_planar_arms())[0]
    with pytest.raises(CmmsError, match="differs from the one planned with"):
        built_plant(paper_scenario("5.1"), three)
    assert built_plant(three_planar_arms(), three).plant.num_velocities() == three.num_velocities


def test_a_remembered_layout_still_checks_the_limit_overrides():
    system = paper_scenario("5.1").to_system()
    plant_layout(system)
    wrong = dataclasses.replace(system, arms=(dataclasses.replace(system.arms[0], effort_limits=(10.0, 10.0)),
                                              system.arms[1]))
    with pytest.raises(CmmsError, match="has 3 joints but 2 effort_limits"):
        PathDynamics(wrong)
    clear_layouts()
    with pytest.raises(CmmsError, match="has 3 joints but 2 effort_limits"):
        PathDynamics(wrong)


def test_threads_share_one_plant_built_on_first_use():
    plant_layout(paper_scenario("5.1"))
    dynamics = PathDynamics(paper_scenario("5.1", object_mass=2.2))
    assert dynamics._model is None
    models, barrier = [], threading.Barrier(4)

    def read():
        barrier.wait()
        models.append(dynamics.model)

    threads = [threading.Thread(target=read) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(models) == 4 and all(model is models[0] for model in models)
    assert dynamics.context is dynamics.context


def test_a_layout_holds_no_overridden_effort_limits():
    clear_layouts()
    first = PathDynamics(paper_scenario("5.1"))  # arm 2 overridden: (100, 80, 50)
    weaker = PathDynamics(paper_scenario("5.3"))  # arm 2 overridden: (70, 50, 30)
    assert weaker.layout is first.layout and weaker.layout.arms[1].limits.effort is None
    assert PlantLayout.of(weaker.model, weaker.system) == weaker.layout
    np.testing.assert_array_equal(CmmsProblem(paper_scenario("5.3")).torque_limits, [100, 80, 50, 70, 50, 30])


def test_a_remembered_layout_refuses_no_more_than_a_plant_does():
    system = paper_scenario("5.1").to_system()
    short = dataclasses.replace(system, arms=(dataclasses.replace(system.arms[0], velocity_limits=(1.0, 1.0)),
                                              system.arms[1]))
    clear_layouts()
    assert PathDynamics(short).layout is PathDynamics(short).layout  # built, then remembered: both accept it
    with pytest.raises(CmmsError, match="has 3 joints but 2 velocity_limits"):
        CmmsProblem(short)


def test_a_plant_built_after_its_model_file_changed_is_refused(tmp_path):
    system = spatial_system(tmp_path)
    layout = plant_layout(system)[0]
    path = spatial_arm_file(tmp_path)
    text = open(path).read()
    with open(path, "w") as file:
        file.write(text.replace("<mass>1.75</mass>", "<mass>2.75</mass>"))
    with pytest.raises(CmmsError, match="differs from the one planned with"):
        built_plant(system, layout)


def test_the_object_may_not_take_an_arm_s_or_a_grasp_s_name():
    system = paper_scenario("5.1").to_system()
    for name in ("arm1", "grasp_2"):
        renamed = dataclasses.replace(system, object=dataclasses.replace(system.object, name=name))
        with pytest.raises(CmmsError, match=f"the object's name {name!r}"):
            CmmsProblem(renamed)


def test_a_missing_package_directory_is_refused_with_a_remembered_layout(tmp_path):
    packages = tmp_path / "meshes"
    packages.mkdir()
    system = paper_scenario("5.1").to_system()
    arm = dataclasses.replace(system.arms[0], package_paths={"meshes": str(packages)})
    with_package = dataclasses.replace(system, arms=(arm, system.arms[1]))
    CmmsProblem(with_package)
    packages.rmdir()
    with pytest.raises(CmmsError, match="package 'meshes''s directory .* does not exist"):
        CmmsProblem(with_package)


def test_model_version_and_symbolic_coefficients_refuse_bad_input(tmp_path):
    from cmms_drake.robots import model_version
    from cmms_drake.symbolic_dynamics import SymbolicCoefficients
    for model in (None, "", 3):
        with pytest.raises(CmmsError, match="the model must be a file path or package:// URL"):
            model_version(model, "arm 1")
    with pytest.raises(CmmsError, match="its model file .* does not exist"):
        model_version(str(tmp_path / "missing.sdf"), "arm 1")
    with pytest.raises(CmmsError, match="package 'p''s directory .* does not exist"):
        model_version(ARM_URL, "arm 1", {"p": str(tmp_path / "none")})
    path = spatial_arm_file(tmp_path)
    assert model_version(path, "arm 1")[0] == path and model_version(path, "arm 1") == model_version(path, "arm 2")
    with pytest.raises(CmmsError, match="model must be a cmms_drake.CmmsModel or PlantLayout, got str"):
        SymbolicCoefficients(paper_scenario("5.1"), "plant")


def test_the_layout_s_limits_helpers_refuse_what_is_not_the_system_s():
    from cmms_drake.model import model_limits, system_joint_limits
    model = build_plant(paper_scenario("5.1"))
    for arm in (-1, 2, 0.5, "0"):
        with pytest.raises(CmmsError, match="arm must be an arm index in"):
            model_limits(model, arm)
    with pytest.raises(CmmsError, match="has 2 arms but 1 arms' model limits"):
        system_joint_limits(paper_scenario("5.1"), [model_limits(model, 0)])
    with pytest.raises(CmmsError, match="the model has 2 arms"):
        PlantLayout.of(model, three_planar_arms())
