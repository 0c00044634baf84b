"""Bad input to the kinematics: one-line errors that name the function and the shape."""

from __future__ import annotations

import numpy as np
import pytest

from omniant.robot.kinematics import forward_kinematics, inverse_kinematics, wheel_matrix_for
from omniant.robot.params import RobotParams

P = RobotParams()


def test_shape_errors_name_the_function_and_the_shape() -> None:
    with pytest.raises(
        ValueError, match=r"^inverse_kinematics: expected shape \(3,\) or \(N, 3\), got \(2,\)$"
    ):
        inverse_kinematics(np.zeros(2), P)
    with pytest.raises(
        ValueError, match=r"^forward_kinematics: expected shape \(3,\) or \(N, 3\), got \(4, 2\)$"
    ):
        forward_kinematics(np.zeros((4, 2)), P)
    with pytest.raises(ValueError, match=r"^wheel_matrix_for: need 3 drive angles, got shape \(2,\)$"):
        wheel_matrix_for([0.0, 120.0], 0.1)
