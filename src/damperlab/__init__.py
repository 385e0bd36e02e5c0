"""damperlab: physical, fast simulation models of automotive shock absorbers.

The design-time Python (definitions, geometry, shim stacks, calibration,
reports) feeds one flat parameter block to the C core, which owns the
equations of motion and the stiff integrator.
"""

from ._core import version as __version__
from .definition import Definition
from .errors import DamperlabError, DefinitionError, MeasurementError
from .model import Damper, Result

__all__ = ["Damper", "Result", "Definition", "DamperlabError", "DefinitionError", "MeasurementError",
           "__version__"]
