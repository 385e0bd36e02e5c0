# SPDX-License-Identifier: Apache-2.0
"""The vehicle side: the damper in a car on a four-post rig.

* :mod:`.definition`: the vehicle (quarter car or 7-DOF car) read from TOML;
* :mod:`.coupling`: the dampers at the corners behind the :class:`Coupling` protocol;
* :mod:`.rig`: the co-simulation master (equilibrium, stepping, reports);
* :mod:`.comfort`: comfort and road-holding figures;
* :mod:`.road`: the post inputs, one module per road format.

The public names of the first four are re-exported here (``vehicle.run(...)``).
"""

from .comfort import (
    BANDS_HZ,
    band_rms,
    compare_bands,
    frequency_response,
    metrics,
    spectra,
    transmissibility,
    weighted,
    wk_weighting,
)
from .coupling import (
    Coupling,
    FMUDamper,
    FVCDamper,
    LinearDamper,
    NativeDamper,
    Stops,
    equivalent_linear_rate,
    make_couplings,
)
from .definition import CORNERS, Corner, G, RigError, Vehicle
from .rig import RigResult, discretise, equilibrium, run, simulate, write

__all__ = [
    "Vehicle",
    "Corner",
    "RigResult",
    "RigError",
    "Coupling",
    "simulate",
    "run",
    "equilibrium",
    "discretise",
    "metrics",
    "wk_weighting",
    "weighted",
    "band_rms",
    "frequency_response",
    "transmissibility",
    "spectra",
    "compare_bands",
    "BANDS_HZ",
    "write",
    "make_couplings",
    "Stops",
    "equivalent_linear_rate",
    "NativeDamper",
    "FMUDamper",
    "FVCDamper",
    "LinearDamper",
    "CORNERS",
    "G",
]
