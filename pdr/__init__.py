"""pdr: smartphone pedestrian dead reckoning indoors.

A recorded walk (accelerometer, gyroscope, magnetometer) becomes a calibrated
grid-north heading, steps and stride lengths, and a trajectory on a floor
plan; every calibration choice is scored by the error of the walked path.
"""

from pdr.errors import CalibrationError, ConfigError, FloorPlanError, PdrInputError, TraceError
from pdr.lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562): ``import pdr`` and the
#: commands that need little (``pdr --help``, ``pdr info``) do not load the floor-plan geometry, the
#: heading provider and the pipeline.
_LAZY = {
    "load_floorplan": "pdr.floorplan",
    "HeadingEstimate": "pdr.heading.provider",
    "HeadingProvider": "pdr.heading.provider",
    "read_trace": "pdr.io",
    "evaluate": "pdr.pipeline.evaluate",
    "run_pipeline": "pdr.pipeline.run",
    "GroundTruth": "pdr.trace",
    "SensorStream": "pdr.trace",
    "Trace": "pdr.trace",
    "TraceMetadata": "pdr.trace",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


__version__ = "0.1.0"

__all__ = [
    "CalibrationError",
    "ConfigError",
    "FloorPlanError",
    "GroundTruth",
    "HeadingEstimate",
    "HeadingProvider",
    "PdrInputError",
    "SensorStream",
    "Trace",
    "TraceError",
    "TraceMetadata",
    "__version__",
    "evaluate",
    "load_floorplan",
    "read_trace",
    "run_pipeline",
]
