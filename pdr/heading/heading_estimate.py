"""One heading estimate of :class:`pdr.heading.provider.HeadingProvider` (re-exported there)."""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["HeadingEstimate"]


class HeadingEstimate(NamedTuple):
    """One heading estimate (per gyroscope sample); immutable (a named tuple: cheap to make, one per sample).

    Attributes
    ----------
    t_s : float
        Time of the gyroscope sample, s (the input's clock).
    heading_deg : float
        Walking direction, degrees clockwise from ``reference`` north, [0, 360).
    device_heading_deg : float
        Azimuth of device +y (Android ``getOrientation``'s azimuth), same north, [0, 360).
    accuracy_deg : float
        1-σ of the device heading, deg (180 before any undisturbed compass measurement): the filter's
        own σ × ``FusionConfig.accuracy_scale`` (0.32, chosen leave-one-trial-out on BROAD). The
        walking direction ``heading_deg`` adds how the phone is held: ``hypot(accuracy_deg, 13.5)``
        for a phone in hand (``PipelineConfig.walking_sigma_deg``, chosen leave-one-floor-out on MS).
    reference : str
        ``magnetic``, ``true`` (a place known) or ``grid`` (a map north known).
    disturbed : bool
        The latest magnetometer sample failed the field check, or the latest compass
        measurement was refused by the filter's gate.
    calibration : str
        The magnetometer calibration in use: ``os`` (the OS-calibrated ``mag``), ``none`` (raw,
        uncorrected), or ``calibration:<method>``.
    """

    t_s: float
    heading_deg: float
    device_heading_deg: float
    accuracy_deg: float
    reference: str
    disturbed: bool
    calibration: str

    def to_dict(self) -> dict:
        """The ``pdr stream`` output line."""
        return {"t_s": self.t_s, "heading_deg": self.heading_deg, "device_heading_deg": self.device_heading_deg,
                "accuracy_deg": self.accuracy_deg, "heading_reference": self.reference,
                "disturbed": self.disturbed}
