"""Dynamics: the gear set's motion in the carrier frame.

* :mod:`.kinematics`: speeds and characteristic frequencies of the rigid gear train;
* :mod:`.model`: Lin & Parker's mass, gyroscopic, centripetal and stiffness matrices;
* :mod:`.mesh_schedule`: the square-wave mesh stiffness with mesh phasing;
* :mod:`.modes`: natural frequencies and mode types;
* :mod:`.modal`: the reduced model and its eigendecomposition per speed;
* :mod:`.stability`: Floquet multipliers, the stability check, predicted zones and charts;
* :mod:`.engine`: exact time stepping;
* :mod:`.channels`: the layout of the engine's output channels.
"""

from .._lazy import lazy_exports

# Eager (it needs only math): the function kinematics must shadow its module's name.
from .kinematics import Kinematics, carrier_speed, kinematics

_LAZY = {
    "ChannelLayout": ".channels",
    "output_names": ".channels",
    "START_STATES": ".engine",
    "Engine": ".engine",
    "Samples": ".engine",
    "Mode": ".modes",
    "natural_modes": ".modes",
    "Stability": ".stability",
    "StabilityChart": ".stability",
    "Zone": ".stability",
    "floquet_multipliers": ".stability",
    "predicted_zones": ".stability",
    "stability_chart": ".stability",
    "stability_margin": ".stability",
}
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
__all__ = sorted([*_LAZY, "Kinematics", "carrier_speed", "kinematics"])
