"""Figure files: a figure path or folder checked before any work, and a figure saved by its extension (safely)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pdr.errors import ConfigError
from pdr.safe_files import write_bytes

__all__ = ["check_figure_path", "check_output_dir", "save_figure", "figure_bytes", "FIGURE_FORMATS"]

#: The figure formats, by file extension.
FIGURE_FORMATS = (".png", ".svg", ".pdf")



def check_figure_path(path: str | Path, option: str) -> Path:
    """``path`` as a figure file to write, checked before any work is done.

    Parameters
    ----------
    path : the file name given by the user
    option : the CLI option it came from (named in the message), e.g. ``"--plot"``

    Raises
    ------
    ConfigError
        The extension is not .png, .svg or .pdf, or the path is an existing folder.
    """
    p = Path(path)
    if p.suffix.lower() not in FIGURE_FORMATS:
        raise ConfigError(
            f"{option} {p}: expected a figure file ending in {', '.join(FIGURE_FORMATS)}, found {p.suffix or 'no extension'!r}"
        )
    if p.is_dir():
        raise ConfigError(f"{option} {p}: expected a figure file, found a folder")
    return p


def check_output_dir(path: str | Path, option: str) -> Path:
    """``path`` as a folder to write figures into (made if missing), checked before any work is done.

    Raises
    ------
    ConfigError
        The path exists and is not a folder.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{option} {p}: expected a folder to write figures into, found an existing file")
    return p


def save_figure(fig: Any, path: str | Path, dpi: int = 150, inputs: Sequence[str | Path | None] = ()) -> Path:
    """Save a figure as PNG, SVG or PDF (by the file's extension); makes the parent folder.

    Written by :func:`pdr.safe_files.write_bytes`: never through a symbolic link at ``path`` nor over
    one of ``inputs`` (both refused), the new file renamed over the old one.

    The file is cropped to what is drawn (``bbox_inches="tight"``): tick labels, axis labels,
    titles and legends are inside it, also for a figure made without constrained layout.

    Parameters
    ----------
    fig : matplotlib Figure, or an artist or Axes of one
        What to save.
    path : str or Path
        The file; its extension picks the format.
    dpi : int
        Dots per inch of a PNG.
    inputs : paths
        The files the figure was made from: ``path`` may not be one of them.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigError
        For another extension; :class:`~pdr.safe_files.OutputRefused` for a link or an input at ``path``.
    """
    p = Path(path)
    if p.suffix.lower() not in FIGURE_FORMATS:
        raise ConfigError(f"{p}: unknown figure format {p.suffix!r}: expected one of {', '.join(FIGURE_FORMATS)}")
    data = figure_bytes(fig, p.suffix, dpi)
    p.parent.mkdir(parents=True, exist_ok=True)
    return write_bytes(p, data, inputs)


def figure_bytes(fig: Any, suffix: str = ".png", dpi: int = 150) -> bytes:
    """A figure's file as bytes (PNG, SVG or PDF by ``suffix``), cropped as :func:`save_figure` crops it."""
    import io

    fmt = suffix.lower().lstrip(".")
    if "." + fmt not in FIGURE_FORMATS:
        raise ConfigError(f"unknown figure format {suffix!r}: expected one of {', '.join(FIGURE_FORMATS)}")
    if hasattr(fig, "figure") and not hasattr(fig, "savefig"):
        fig = fig.figure
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight", pad_inches=0.05)
    return buf.getvalue()
