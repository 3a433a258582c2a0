"""pdr: smartphone pedestrian dead reckoning indoors.

A recorded walk (accelerometer, gyroscope, magnetometer) becomes a calibrated
grid-north heading, steps and stride lengths, and a trajectory on a floor
plan; every calibration choice is scored by the error of the walked path.
"""

from pdr.errors import CalibrationError, ConfigError, FloorPlanError, PdrInputError, TraceError
from pdr.floorplan import load_floorplan
from pdr.heading.provider import HeadingEstimate, HeadingProvider
from pdr.io import read_trace
from pdr.pipeline.evaluate import evaluate
from pdr.pipeline.run import run_pipeline
from pdr.trace import GroundTruth, SensorStream, Trace, TraceMetadata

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
