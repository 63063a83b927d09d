"""Registry of the thesis's sliding-mode controllers: gains, bounds, defaults and shipped presets.

Names are the thesis's, case-sensitive: CSMC, ISMC, ISMC_h, ISMC_b, AISMC_p, AISMC_ph, AISMC_r,
AISMC_rh, CSTSMC, ACSTSMC_t. The active (AFTC) variants use the same gains; the fault
compensation (3.1) is a separate block of the diagram.

The package is split along its seams; everything public is re-exported here, so
``from aerialftc.controllers import default_gains`` is the import to use:

* :mod:`~aerialftc.controllers.gains` — one frozen, validated gains dataclass per controller;
* :mod:`~aerialftc.controllers.registry` — :class:`ControllerSpec` per name, the known vehicles;
* :mod:`~aerialftc.controllers.presets` — defaults per vehicle and the thesis's printed gain sets;
* :mod:`~aerialftc.controllers.bounds` — tuning bounds (Tables 5.3 / 6.2 / 6.3), tuning vectors
  and gains from a TOML mapping.
"""

from aerialftc.controllers.bounds import (
    check_tuning_bounds,
    field_bounds,
    gains_from_mapping,
    gains_from_vector,
    gains_to_vector,
    tuning_bounds,
    tuning_labels,
)
from aerialftc.controllers.gains import (
    ACSTSMCtGains,
    AISMCpGains,
    AISMCphGains,
    AISMCrGains,
    AISMCrhGains,
    CSMCGains,
    CSTSMCGains,
    ISMCbGains,
    ISMCGains,
    ISMChGains,
)
from aerialftc.controllers.presets import PRESETS, Preset, default_gains, preset
from aerialftc.controllers.registry import CONTROLLER_NAMES, ControllerSpec, controller_spec

__all__ = [
    "ACSTSMCtGains",
    "AISMCpGains",
    "AISMCphGains",
    "AISMCrGains",
    "AISMCrhGains",
    "CONTROLLER_NAMES",
    "CSMCGains",
    "CSTSMCGains",
    "ControllerSpec",
    "ISMCGains",
    "ISMCbGains",
    "ISMChGains",
    "PRESETS",
    "Preset",
    "check_tuning_bounds",
    "controller_spec",
    "default_gains",
    "field_bounds",
    "gains_from_mapping",
    "gains_from_vector",
    "gains_to_vector",
    "preset",
    "tuning_bounds",
    "tuning_labels",
]
