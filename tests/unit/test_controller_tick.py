"""BaseControllerFixed's per-tick model quantities against their plain computations, bit for bit.

The controller computes some quantities in a cheaper form than the obvious
one (a cached triangle mask); each must give exactly the obvious one's numbers.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from base_controllers.base_controller_fixed import (
    SET_POINT_ACCELERATION,
    SET_POINT_ACCELERATION_FLOOR,
    SET_POINT_EFFORT_SHARE,
    BaseControllerFixed,
)
from base_controllers.utils.set_point_limiter import feasible_acceleration


@pytest.fixture(scope="module")
def controller():
    controller = BaseControllerFixed("ur5", transport="in_process")
    controller.startSimulator("empty")
    controller.loadModelAndPublishers()
    yield controller
    controller.deregister_node()


def _states(n: int = 20):
    rng = np.random.default_rng(7)
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 6), rng.uniform(-2.0, 2.0, 6)


def _mass_by_columns(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """M(q) column by column from inverse dynamics: M e_i = rnea(q, 0, e_i) - g(q) (independent of crba)."""
    data = model.createData()
    gravity = pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv))
    return np.column_stack([pin.rnea(model, data, q, np.zeros(model.nv), e) - gravity for e in np.eye(model.nv)])


def test_feasible_acceleration_is_the_plain_formula(controller) -> None:
    """The whole |M(q)| (from inverse dynamics, not crba) and the bias h = nle(q, qd): the same bounds.

    Pinocchio 4's crba fills the whole matrix, Pinocchio 3's the upper
    triangle: a mirror of the upper triangle is right for both, a sum of the
    matrix and its mirrored strict upper triangle doubles the lower terms on 4.
    """
    for q, qd in _states():
        controller.q, controller.qd = q, qd
        controller.updateKinematicsDynamics()
        mass = np.abs(_mass_by_columns(controller.model, q))
        plain = feasible_acceleration(
            mass,
            pin.nonLinearEffects(controller.model, controller.model.createData(), q, qd),
            np.asarray(controller.model.effortLimit, dtype=float),
            np.full(6, SET_POINT_ACCELERATION),
            SET_POINT_EFFORT_SHARE,
            SET_POINT_ACCELERATION_FLOOR,
        )
        np.testing.assert_allclose(controller.feasible_set_point_acceleration(), plain, rtol=1e-12, atol=0.0)


def test_kinematics_read_late_are_those_of_the_update(controller) -> None:
    """x_ee, w_R_e, g now, J6 / J / h on first read: Pinocchio's eager numbers at the updated (q, qd), even when
    the model's data computed something else in between (the lab's fk) and the state moved on."""
    model, data = controller.model, controller.model.createData()
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for q, qd in _states():
        controller.q, controller.qd = q, qd
        controller.updateKinematicsDynamics()
        pin.computeJointJacobians(model, data, q)
        placement = pin.updateFramePlacement(model, data, controller.ee_frame_id)
        J6 = pin.getFrameJacobian(model, data, controller.ee_frame_id, lwa)
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        h = pin.nonLinearEffects(model, data, q, qd).copy()
        controller.robot.framePlacement(-q, controller.ee_frame_id, update_kinematics=True)
        controller.q, controller.qd = q + 0.1, qd + 0.1
        np.testing.assert_array_equal(controller.x_ee, placement.translation)
        np.testing.assert_array_equal(controller.w_R_e, placement.rotation)
        np.testing.assert_array_equal(controller.g, g)
        np.testing.assert_array_equal(controller.h, h)
        np.testing.assert_array_equal(controller.J, J6[:3])
        np.testing.assert_array_equal(controller.J6, J6)
