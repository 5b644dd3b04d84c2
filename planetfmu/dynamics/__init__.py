"""Dynamics: the gear set's motion in the carrier frame.

* :mod:`.kinematics`: speeds and characteristic frequencies of the rigid gear train;
* :mod:`.model`: Lin & Parker's mass, gyroscopic, centripetal and stiffness matrices;
* :mod:`.mesh_schedule`: the square-wave mesh stiffness with mesh phasing;
* :mod:`.modes`: natural frequencies and mode types;
* :mod:`.modal`: the reduced model and its eigendecomposition per speed;
* :mod:`.engine`: exact time stepping;
* :mod:`.channels`: the layout of the engine's output channels.
"""

from .channels import ChannelLayout, output_names
from .engine import START_STATES, Engine, Samples
from .kinematics import Kinematics, carrier_speed, kinematics
from .modes import Mode, natural_modes

__all__ = [
    "START_STATES",
    "ChannelLayout",
    "Engine",
    "Kinematics",
    "Mode",
    "Samples",
    "carrier_speed",
    "kinematics",
    "natural_modes",
    "output_names",
]
