"""Drivetrain components around the gearbox: a speed-controlled motor, a compliant shaft, a load.

Library physics (numpy and scipy only), each integrated exactly over a
communication step with its inputs held, and a library-level Jacobi loop
of the whole drivetrain with a rigid gearbox stand-in.  SI units throughout;
speeds are positive in the direction of rotation and every torque is named
for the power flow motor -> gearbox -> shaft -> load (positive when power
flows that way).  docs/drivetrain.md.
"""

from .coupling import PAPER_RATIO, DrivetrainRecord, RigidGearbox, jacobi_drivetrain
from .load import LOAD_DEFAULTS, PAPER_CARRIER_SPEED, PAPER_CARRIER_TORQUE, TORQUE_LAWS, Load, LoadOutputs
from .motor import MOTOR_DEFAULTS, Motor, MotorOutputs
from .shaft import SHAFT_DEFAULTS, Shaft, ShaftOutputs

__all__ = [
    "Motor", "MotorOutputs", "MOTOR_DEFAULTS",
    "Shaft", "ShaftOutputs", "SHAFT_DEFAULTS",
    "Load", "LoadOutputs", "LOAD_DEFAULTS", "TORQUE_LAWS",
    "RigidGearbox", "DrivetrainRecord", "jacobi_drivetrain",
    "PAPER_RATIO", "PAPER_CARRIER_SPEED", "PAPER_CARRIER_TORQUE",
]
