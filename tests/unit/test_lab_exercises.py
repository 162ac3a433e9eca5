"""The lab's exercises by class (``lab_exercises/L8_exercises``): registry, refusals, world obstacles, an added exercise.

No ROS master: the in-process transport. The whole runs of every exercise are
in test_lab_whole_runs.py; here the seams between the loop and the classes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from base_controllers.components.obstacle_avoidance.convex_obstacles import BoxObstacle, CylinderObstacle
from base_controllers.components.obstacle_avoidance.obstacle_avoidance import DEFAULT_DAMPING
from base_controllers.components.obstacle_avoidance.potential_fields import FieldGains
from base_controllers.utils.parameters import ConfigError, Constraint
from lab_exercises import L8_conf
from lab_exercises.L8_admittance import SIMULATOR_START, LabAdmittanceController, headline, load_parameters
from lab_exercises.L8_exercises import registry
from lab_exercises.L8_exercises.exercise import Exercise
from lab_exercises.L8_exercises.potential_fields import planner_obstacles
from ros_impedance_controller.world_description import WorldError, load_world

#: The lab text's obstacles (ERRATA: tavolo_obstacles), world frame, m.
LAB_CUBE = {"center": (0.125, 0.75, 0.975), "side": 0.25}
LAB_CYLINDER = {"center": (0.6, 0.25, 1.0), "radius": 0.125, "height": 0.3}
#: PyBullet's collision margin around a convex shape, m (its AABB is that much larger on every side).
AABB_MARGIN = 0.03


def _load(values: dict) -> tuple[dict, dict]:
    return load_parameters(values.get, set(values))


def _controller(values: dict, world: str | None = None) -> LabAdmittanceController:
    """A lab controller in process, its simulator started and its components built (not run)."""
    lab, robot = _load(values)
    controller = LabAdmittanceController(lab, robot, "in_process", {"q_init": SIMULATOR_START.copy()})
    controller.startSimulator(world, use_torque_control=robot["control_type"] == "torque")
    controller.loadModelAndPublishers()
    return controller


# ---------------------------------------------------------------- registry and refusals


def test_every_exercise_id_has_its_class_and_the_parameter_offers_exactly_those() -> None:
    assert L8_conf.EXERCISES == ("1.1", "1.2", "1.3", "1.4", "1.5", "2.3", "2.4", "2.5", "3")
    assert tuple(registry.REGISTRY) == L8_conf.EXERCISES
    assert L8_conf.CONSTRAINTS["exercise"].choices == L8_conf.EXERCISES
    for exercise in L8_conf.EXERCISES:
        assert issubclass(registry.exercise_class(exercise), Exercise)


@pytest.mark.parametrize("bad", ["4.2", "", "1.6", "2"])
def test_a_bad_exercise_id_is_refused_naming_every_valid_one(bad: str) -> None:
    with pytest.raises(ConfigError) as refused:
        _load({"exercise": bad})
    message = str(refused.value)
    assert "'exercise'" in message and repr(bad) in message
    assert all(exercise in message for exercise in L8_conf.EXERCISES)


def test_a_bad_exercise_id_given_to_the_controller_moves_nothing() -> None:
    """Refused at construction: before any simulator or transport exists."""
    lab, robot = _load({})
    lab["exercise"] = "4.2"
    with pytest.raises(ConfigError, match=r"'4\.2' is not one of 1\.1, 1\.2, 1\.3, 1\.4, 1\.5, 2\.3, 2\.4, 2\.5, 3"):
        LabAdmittanceController(lab, robot, "in_process")


@pytest.mark.parametrize("removed", ["control_mode", "gripper_sim", "w_postural"])
def test_a_removed_parameter_is_refused_with_the_reason(removed: str) -> None:
    with pytest.raises(ConfigError, match=f"parameter '{removed}' was removed: "):
        _load({removed: "point"})


def test_exercise_3_needs_torque_and_no_real_robot() -> None:
    with pytest.raises(ConfigError, match=r"exercise 3 \(potential fields\) needs control_type torque"):
        _load({"exercise": "3", "control_type": "position"})
    with pytest.raises(ConfigError, match=r"exercise 3 \(potential fields\) is refused with real_robot true"):
        _load({"exercise": "3", "control_type": "torque", "real_robot": True})


def test_headline_lines_come_from_the_exercise_class() -> None:
    base = {
        "sim_time": 2.0,
        "wall_time": 1.0,
        "real_time_factor": 2.0,
        "ticks": 2000,
        "missed_ticks": 0,
        "error": None,
        "final_joint_error": 2.5e-5,
    }
    assert headline({**base, "exercise": "1.2"})[1] == "1.2: final joint error 2.50e-05 rad"
    pose = headline({**base, "exercise": "1.4", "final_position_error": 1.2e-5, "final_orientation_error": 3e-6})
    assert pose[1] == "1.4: tool0 0.0120 mm from the reference, orientation error 3.00e-06 rad"
    payload = headline({**base, "exercise": "2.5", "payload_estimate": 1.4996, "payload_mass": 1.5})
    assert payload[1:] == ["2.5: final joint error 2.50e-05 rad", "2.5: payload estimate 1.500 kg (attached 1.5 kg)"]


# ---------------------------------------------------------------- one source of truth


def test_the_planner_defaults_are_the_labs() -> None:
    gains = FieldGains()
    np.testing.assert_array_equal(L8_conf.lab_params["planner_damping"], DEFAULT_DAMPING)
    assert L8_conf.lab_params["planner_damping"] is not DEFAULT_DAMPING
    assert (L8_conf.lab_params["k_a"], L8_conf.lab_params["d_attr"]) == (gains.k_a, gains.d)
    assert (L8_conf.lab_params["k_r"], L8_conf.lab_params["d_0"]) == (gains.k_r, gains.d_0)


def test_the_planners_obstacles_are_the_simulated_worlds() -> None:
    """Exercise 3: the planner holds the lab text's cube and cylinder, as the simulator's bodies stand."""
    controller = _controller({"exercise": "3", "control_type": "torque", "planner_damping": [1, 2, 3, 4, 5, 6]})
    try:
        planner = controller.family.planner
        assert controller.world_name == "tavolo_obstacles"
        assert planner.obstacle_names == ("cube", "cylinder")
        cube, cylinder = planner.obstacles
        assert isinstance(cube, BoxObstacle) and isinstance(cylinder, CylinderObstacle)
        np.testing.assert_array_equal(cube.center, LAB_CUBE["center"])
        np.testing.assert_array_equal(cube.size, np.full(3, LAB_CUBE["side"]))
        np.testing.assert_array_equal(cylinder.center, LAB_CYLINDER["center"])
        assert (cylinder.radius, cylinder.height) == (LAB_CYLINDER["radius"], LAB_CYLINDER["height"])
        simulator = controller.transport.simulator
        for obstacle in planner.obstacles:
            low, high = (
                np.array(v) for v in pb.getAABB(simulator.world_bodies[obstacle.name], physicsClientId=simulator.client)
            )
            half = (
                cube.size / 2 if obstacle is cube else np.array([cylinder.radius, cylinder.radius, cylinder.height / 2])
            )
            np.testing.assert_allclose((low + high) / 2, obstacle.center, atol=1e-6)
            assert np.all((high - low) / 2 >= half - 1e-6) and np.all((high - low) / 2 <= half + AABB_MARGIN)
        np.testing.assert_array_equal(planner.damping, [1, 2, 3, 4, 5, 6])
        assert controller.obstacle_distances.shape == (len(planner.control_point_frames), 2)
    finally:
        controller.deregister_node()


def test_the_planner_follows_another_world_file(tmp_path: Path) -> None:
    """A world with the cube moved and a third obstacle: the planner has exactly those."""
    world = tmp_path / "moved.yaml"
    world.write_text(
        "objects:\n"
        "  - {name: floor, shape: plane, position: [0, 0, 0]}\n"
        "  - {name: cube, shape: box, size: [0.2, 0.3, 0.1], position: [0.1, 0.8, 0.95], obstacle: true}\n"
        "  - {name: post, shape: cylinder, radius: 0.05, height: 0.5, position: [0.9, 0.1, 1.1], obstacle: true}\n"
        "  - {name: shelf, shape: box, size: [0.1, 0.1, 0.1], position: [0.0, 0.0, 2.5]}\n"
        "  - {name: crate, shape: box, size: [0.1, 0.1, 0.1], position: [0.2, 0.2, 0.9], obstacle: true}\n"
    )
    controller = _controller({"exercise": "3", "control_type": "torque"}, world=str(world))
    try:
        planner = controller.family.planner
        assert planner.obstacle_names == ("cube", "post", "crate")
        np.testing.assert_allclose(planner.getObstacle("cube").lower, [0.0, 0.65, 0.9], rtol=0, atol=1e-15)
        np.testing.assert_allclose(planner.getObstacle("cube").upper, [0.2, 0.95, 1.0], rtol=0, atol=1e-15)
        post = planner.getObstacle("post")
        assert (post.radius, post.height, tuple(post.center)) == (0.05, 0.5, (0.9, 0.1, 1.1))
        assert controller.obstacle_distances.shape == (len(planner.control_point_frames), 3)
        assert sorted(controller.transport.simulator.world_bodies) == ["crate", "cube", "floor", "post", "shelf"]
    finally:
        controller.deregister_node()


def test_a_plane_cannot_be_a_planner_obstacle(tmp_path: Path) -> None:
    world = tmp_path / "plane.yaml"
    world.write_text("objects:\n  - {name: ground, shape: plane, position: [0, 0, 0], obstacle: true}\n")
    with pytest.raises(WorldError, match="'ground': a plane cannot be an obstacle of the planner"):
        planner_obstacles(load_world(str(world)))
    assert planner_obstacles(load_world("tavolo")) == []


# ---------------------------------------------------------------- adding an exercise


class HoldPose(Exercise):
    """A made-up exercise: hold q_0 + 0.1 rad on the last joint; its figure: the final error on that joint."""

    title = "hold a pose"
    OFFSET = 0.1

    def setup(self) -> None:
        self.q_hold = self.controller.q0.copy()
        self.q_hold[-1] += self.OFFSET

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.controller
        return self.q_hold, np.zeros(len(c.joint_names)), c.g

    def figures(self) -> dict:
        return {"wrist_3_error": float(abs(self.controller.q[-1] - self.q_hold[-1]))}

    @classmethod
    def headline(cls, summary: dict) -> list[str]:
        return [f"{summary['exercise']}: wrist 3 {summary['wrist_3_error'] * 1e3:.3f} mrad from its target"]


def test_an_added_exercise_needs_its_class_and_one_registry_line(tmp_path: Path, monkeypatch) -> None:
    """The loop, the results and the parameter check take a new class from the registry, nothing else."""
    monkeypatch.setitem(registry.REGISTRY, "9.9", HoldPose)
    # L8_conf reads the registry once, at import: what adding the line to registry.py gives.
    monkeypatch.setitem(L8_conf.CONSTRAINTS, "exercise", Constraint(choices=tuple(registry.REGISTRY)))
    from lab_exercises.L8_admittance import run_lab

    summary = run_lab({"exercise": "9.9", "duration": 1.5, "results_dir": str(tmp_path)})
    assert summary["error"] is None and summary["missed_ticks"] == 0
    assert summary["wrist_3_error"] < 1e-3
    q_0 = load_parameters(lambda _: None)[1]["q_0"]
    assert math.isclose(summary["final_q"][-1], q_0[-1] + HoldPose.OFFSET, abs_tol=1e-3)
    assert headline(summary)[-1].startswith("9.9: wrist 3 ")
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "joint_position.png").is_file()


def test_exercise_3_in_a_world_without_obstacles_runs_on_the_attraction_alone(tmp_path: Path) -> None:
    """world tavolo: no obstacle for the planner either (no distances, no repulsion), the results still written."""
    from lab_exercises.L8_admittance import run_lab

    summary = run_lab(
        {"exercise": "3", "control_type": "torque", "duration": 0.5, "results_dir": str(tmp_path)},
        sim_options={"world": "tavolo"},
    )
    assert summary["error"] is None and summary["missed_ticks"] == 0
    assert math.isnan(summary["min_obstacle_distance"]) and summary["goal_clearance"] == math.inf
    assert "obstacle_distances.png" in summary["plots"] and "tool_path_3d.png" in summary["plots"]
    assert headline(summary)[-1].endswith(" mm from the goal, no obstacle in the world")
