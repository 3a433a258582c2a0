"""Positioners: the :class:`Positioner` protocol, its registry, and dead reckoning.

A positioner turns the walk's steps (time, heading, stride) into positions on the map. The
pipeline picks one by name from :data:`POSITIONERS` (``PipelineConfig.positioner``); dead
reckoning is built in, the map-matching particle filter registers itself the same way, and a
user's own positioner is any object with ``name`` and ``position(steps)``, registered with
:func:`register_positioner`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pdr.errors import ConfigError
from pdr.registry import Registry

__all__ = ["StepInput", "Positions", "Positioner", "DeadReckoning", "POSITIONERS", "register_positioner",
           "register_defaults"]


@dataclass(frozen=True)
class StepInput:
    """What a positioner gets.

    Attributes
    ----------
    t_s : (M,) float
        Step times (end of each step), s, on the clock of the positions wanted.
    heading_rad : (M,) float
        Walking direction of each step, rad clockwise from the frame's +y axis.
    stride_m : (M,) float
    heading_sigma_deg : (M,) float or None
        1-σ of each step's walking direction, deg: the device heading's accuracy and the spread of
        how the phone is held (``PipelineConfig.walking_sigma_deg``) together.
    start_xy_m : (float, float)
        Position before the first step, frame metres.
    start_t_s : float
    floorplan : FloorPlan or None
        The plan (the start level's, for a venue).
    venue : Venue or None
        Every level of a multi-level plan (:func:`pdr.floorplan.load_venue`).
    start_level : int
        Index into ``venue.levels`` of the level at the start.
    level_change : (M,) int or None
        Levels changed at each step by the barometer (:mod:`pdr.motion.floors`): non-zero at the last
        step of a floor change.
    changing : (M,) bool or None
        Steps inside a barometric floor change.
    stride_fitted : bool
        Whether the strides come from a profile fitted to the walker (``pdr profile``), not the
        default model: how far off they may be.
    heading_t_s : (M,) float or None
        When each step's heading was taken (the middle of the step), s.
    start_known : bool
        False when nothing gave the start (no truth, no ``--start``): ``start_xy_m`` is then only
        the frame's origin; map matching spreads its particles over the walkable area.
    floor : (M,) float or None
        The barometer's floor of every step (:func:`pdr.position.levels.floors_per_step`, from the
        truth's first floor, else 0); the track's floor where the positioner gives none.
    device_sigma_deg : (M,) float or None
        1-σ of the device heading alone at each step (the heading source's ``accuracy_deg``), deg;
        None: ``heading_sigma_deg`` stands for it.
    """

    t_s: np.ndarray
    heading_rad: np.ndarray
    stride_m: np.ndarray
    start_xy_m: tuple[float, float]
    start_t_s: float
    heading_sigma_deg: np.ndarray | None = None
    floorplan: Any = None
    venue: Any = None
    start_level: int = 0
    level_change: np.ndarray | None = None
    changing: np.ndarray | None = None
    stride_fitted: bool = False
    device_sigma_deg: np.ndarray | None = None
    start_known: bool = True
    heading_t_s: np.ndarray | None = None
    floor: np.ndarray | None = None


@dataclass(frozen=True)
class Positions:
    """A positioner's output: the position after each step.

    Attributes
    ----------
    x_m, y_m : (M,) float
    sigma_m : (M,) float or None
        1-σ horizontal uncertainty of each position, m.
    info : dict
        For display only.
    floor : (M,) float or None
        The level of each position, as its ordinal (multi-level plans).
    report : object or None
        What the positioner learnt (map matching: :class:`pdr.position.mapmatch.MatchReport`).
    start_xy_m : (float, float) or None
        Where the positioner put the start when ``StepInput.start_known`` was False.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    sigma_m: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    floor: np.ndarray | None = None
    report: Any = None
    start_xy_m: tuple[float, float] | None = None


@runtime_checkable
class Positioner(Protocol):
    """A positioner: ``name`` and ``position(steps) -> Positions``."""

    name: str

    def position(self, steps: StepInput) -> Positions:
        """Positions after each step."""
        ...


def register_defaults(registry: Registry) -> None:
    """The built-in positioners: dead reckoning and the particle-filter map matching (:mod:`pdr.position.mapmatch`)."""
    from pdr.position.mapmatch import ParticleFilter

    for p in (DeadReckoning(), ParticleFilter()):
        registry.add(p.name, p)


#: name -> positioner; the built-in ones are added by :func:`register_defaults` on first use.
POSITIONERS: Registry = Registry(lambda reg: register_defaults(reg))


def register_positioner(positioner: Positioner) -> Positioner:
    """Add a positioner to :data:`POSITIONERS`; returns it."""
    if not isinstance(positioner, Positioner):
        raise ConfigError(f"positioner: expected name and position(steps), found {positioner!r}")
    POSITIONERS.load().add(positioner.name, positioner)
    return positioner


class DeadReckoning:
    """``p_i = p_0 + Σ_{j ≤ i} L_j (sin ψ_j, cos ψ_j)`` (:func:`pdr.position.track.dead_reckon`).

    Uncertainty: a heading error lasts (a bias, a disturbed stretch), so the cross-track error of
    consecutive steps adds up: ``σ_i = Σ_{j ≤ i} L_j σ_ψ,j`` (σ in radians), combined with a 5 %
    stride error that does not (``sqrt(Σ (0.05 L_j)²)``). Without heading accuracies only the
    stride part is given.
    """

    name = "dead-reckoning"
    stride_sigma_fraction = 0.05

    def position(self, steps: StepInput) -> Positions:
        """Integrate the steps from the start point."""
        from pdr.position.track import dead_reckon

        x, y = dead_reckon(steps.heading_rad, steps.stride_m, steps.start_xy_m)
        L = np.asarray(steps.stride_m, dtype=np.float64)
        along = np.sqrt(np.cumsum((self.stride_sigma_fraction * L) ** 2))
        if steps.heading_sigma_deg is None:
            return Positions(x_m=x, y_m=y, sigma_m=along)
        cross = np.cumsum(L * np.radians(np.minimum(np.asarray(steps.heading_sigma_deg, dtype=np.float64), 180.0)))
        return Positions(x_m=x, y_m=y, sigma_m=np.hypot(cross, along))

