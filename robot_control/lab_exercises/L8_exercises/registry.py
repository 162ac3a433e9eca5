"""Which class runs each exercise of lab 8: the one place that lists the exercise ids.

Adding an exercise: write its class (an ``Exercise`` subclass, see
``exercise.py``) in a new file of this folder, and add one line below. Its
id then becomes a valid value of the ``exercise`` parameter.
"""

from __future__ import annotations

from base_controllers.utils.parameters import ConfigError
from lab_exercises.L8_exercises.admittance import AdmittanceMovingPosture, AdmittancePush
from lab_exercises.L8_exercises.cartesian_references import CartesianPolynomial, CartesianPose, CartesianPosition
from lab_exercises.L8_exercises.exercise import Exercise
from lab_exercises.L8_exercises.joint_references import JointHoming, JointSinusoid
from lab_exercises.L8_exercises.payload_estimation import PayloadEstimation
from lab_exercises.L8_exercises.potential_fields import PotentialFields

#: Exercise id (the lab text's numbering) -> the class that runs it.
REGISTRY: dict[str, type[Exercise]] = {
    "1.1": JointHoming,
    "1.2": JointSinusoid,
    "1.3": CartesianPosition,
    "1.4": CartesianPose,
    "1.5": CartesianPolynomial,
    "2.3": AdmittancePush,
    "2.4": AdmittanceMovingPosture,
    "2.5": PayloadEstimation,
    "3": PotentialFields,
}


def exercise_class(exercise: str) -> type[Exercise]:
    """The class of exercise ``exercise``. Raises ConfigError naming the valid ids."""
    try:
        return REGISTRY[exercise]
    except KeyError:
        raise ConfigError(f"parameter 'exercise': {exercise!r} is not one of {', '.join(REGISTRY)}") from None
