"""Errors raised by pdr for bad input.

Library code raises these; only the CLI turns them into exit code 2 and one
line on stderr. Every message says where (file, line), what was expected and
what was found.
"""

from __future__ import annotations

__all__ = ["PdrInputError", "TraceError", "CalibrationError", "FloorPlanError", "ConfigError"]


class PdrInputError(ValueError):
    """Base class of every bad-input error (CLI exit code 2)."""


class TraceError(PdrInputError):
    """A recording cannot be read or is not what a stage needs."""


class CalibrationError(PdrInputError):
    """A magnetometer calibration cannot be fitted, or was rejected."""


class FloorPlanError(PdrInputError):
    """A floor plan cannot be read or is invalid."""


class ConfigError(PdrInputError):
    """An option, profile or calibration file is invalid."""
