"""Silage volume per metre along the feed alley: where along the alley the feed runs out.

The alley direction is the one the volume is gridded along: the principal axis
of the silage footprint on the floor (:mod:`reconstruction.volume`). The camera
trajectory only orients and anchors it: positions count in the robot's driving
direction (first camera to last) from the first camera's place along the alley.
The height map's rows (one cell long) are summed into bins of ``bin_width``
metres, each row into the bin holding its centre, so the bins' volumes add up
to the total volume exactly. A row is observed where it holds feed or where bare
floor covers at least half of the windrow's band across the alley; a bin none
of whose rows was observed is ``unobserved`` (no value, not zero).
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from labeling.errors import BarnlabError
from reconstruction.volume import VolumeResult

PARTLY_OBSERVED = 0.9  # a bin with less than this share of its rows observed is "partly observed"


@dataclass
class VolumeProfile:
    """Per bin of ``bin_width`` metres along the alley: feed volume and the share of it that was seen."""

    run: str
    bin_width: float
    starts: np.ndarray  # K bin starts, metres along the alley from the first camera
    volumes: np.ndarray  # K volumes in m³ (of the observed part of each bin)
    observed: np.ndarray  # K shares in [0, 1] of each bin's length that was observed
    origin: np.ndarray  # position 0 on the floor, model frame
    direction: np.ndarray  # unit vector of increasing position, model frame

    @property
    def centres(self) -> np.ndarray:
        return self.starts + 0.5 * self.bin_width

    @property
    def per_metre(self) -> np.ndarray:
        """m³ per metre of each bin; NaN where nothing of the bin was observed."""
        return np.where(self.observed > 0, self.volumes / self.bin_width, np.nan)

    @property
    def total_m3(self) -> float:
        return float(self.volumes.sum())

    def statuses(self) -> list[str]:
        """``observed``, ``partly observed`` or ``unobserved`` per bin."""
        return ["unobserved" if share == 0 else "partly observed" if share < PARTLY_OBSERVED else "observed"
                for share in self.observed]

    def csv(self) -> str:
        """The profile as CSV: one row per bin, blank m³/m where unobserved."""
        lines = ["position_m,start_m,end_m,volume_m3_per_m,volume_m3,observed_share,status"]
        for start, per_metre, volume, share, status in zip(self.starts, self.per_metre, self.volumes,
                                                           self.observed, self.statuses()):
            value = "" if np.isnan(per_metre) else f"{per_metre:.5f}"
            lines.append(f"{start + 0.5 * self.bin_width:.3f},{start:.3f},{start + self.bin_width:.3f},{value},"
                         f"{volume:.5f},{share:.3f},{status}")
        return "\n".join(lines) + "\n"

    def describe(self) -> str:
        """One line: bins, their width, and where the alley was not seen."""
        unseen = int((self.observed == 0).sum())
        return (f"{len(self.starts)} bins of {self.bin_width:g} m from {self.starts[0]:.2f} m to "
                f"{self.starts[-1] + self.bin_width:.2f} m along the alley"
                + (f", {unseen} unobserved" if unseen else ""))


def check_bin_width(bin_width: float) -> None:
    """BarnlabError unless ``bin_width`` (metres) is positive."""
    if not bin_width > 0:
        raise BarnlabError(f"the profile's bin width must be positive, not {bin_width:g} m", setting="bin width")


def volume_profile(volume: VolumeResult, camera_positions: np.ndarray, run: str,
                   bin_width: float = 0.25) -> VolumeProfile:
    """The profile of ``volume`` in bins of ``bin_width`` metres (rounded to whole grid cells).

    ``camera_positions`` (K×3, model frame, in recording order) orient the axis
    and give position 0 (see the module docstring).
    """
    grid, cell = volume.grid, volume.cell_size
    check_bin_width(bin_width)
    if not len(camera_positions):
        raise BarnlabError("the reconstruction has no camera pose to place the profile along the alley")
    bin_width = max(1, round(bin_width / cell)) * cell
    cameras = grid.coordinates(camera_positions)
    sign = 1.0 if cameras[-1] >= cameras[0] else -1.0
    row_volume = volume.height_map.sum(axis=1) * cell * cell
    rows = np.union1d(np.flatnonzero(row_volume > 0), grid.floor_rows)
    if not len(rows):
        raise BarnlabError("no part of the alley holds feed or shows bare floor")
    span = np.arange(rows.min(), rows.max() + 1)
    positions = sign * (grid.start + (span + 0.5) * cell - cameras[0])
    bins = np.floor(positions / bin_width).astype(np.int64)
    first = int(bins.min())
    index = bins - first
    count = int(index.max()) + 1
    inside = (span >= 0) & (span < len(row_volume))
    volumes = np.bincount(index[inside], weights=row_volume[span[inside]], minlength=count)
    seen = np.bincount(index, weights=np.isin(span, rows).astype(np.float64), minlength=count)
    observed = np.clip(seen * cell / bin_width, 0.0, 1.0)
    origin = grid.origin + grid.along * cameras[0]
    return VolumeProfile(run, bin_width, (first + np.arange(count)) * bin_width, volumes, observed, origin,
                         sign * grid.along)


def write_profile(profile: VolumeProfile, out) -> tuple[str, str]:
    """Write ``OUT.csv`` and ``OUT.png`` (the plot) atomically; return both paths."""
    from pathlib import Path

    from labeling.atomic import atomic_file, write_bytes, write_text

    out = Path(out)
    base = out.with_suffix("") if out.suffix.lower() in (".csv", ".png") else out
    csv_path, png_path = base.with_name(base.name + ".csv"), base.with_name(base.name + ".png")
    with atomic_file(csv_path) as temporary:
        write_text(temporary, profile.csv())
    with atomic_file(png_path) as temporary:
        write_bytes(temporary, profile_png(profile))
    return str(csv_path), str(png_path)


def profile_png(profile: VolumeProfile, size: tuple[float, float] = (9.0, 3.6)) -> bytes:
    """The profile as a PNG bar chart (matplotlib, no display needed): m³/m per bin, unobserved bins hatched."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    figure = Figure(figsize=size, dpi=110, layout="constrained")
    axes = figure.subplots()
    per_metre = np.nan_to_num(profile.per_metre)
    statuses = profile.statuses()
    colours = {"observed": "#6aa84f", "partly observed": "#b6d7a8", "unobserved": "none"}
    top = max(float(per_metre.max(initial=0.0)), 1e-3) * 1.1
    for start, value, status in zip(profile.starts, per_metre, statuses):
        if status == "unobserved":
            axes.bar(start, top, profile.bin_width, align="edge", color="none", edgecolor="#999999", hatch="//",
                     linewidth=0)
        else:
            axes.bar(start, value, profile.bin_width, align="edge", color=colours[status], edgecolor="#38761d",
                     linewidth=0.5)
    axes.set_xlim(profile.starts[0], profile.starts[-1] + profile.bin_width)
    axes.set_ylim(0, top)
    axes.set_xlabel("position along the alley (m, from the first camera, in driving direction)")
    axes.set_ylabel("silage (m³ per metre)")
    axes.set_title(f"run {profile.run}: {profile.total_m3:.3f} m³ of silage along the alley, "
                   f"{profile.bin_width:g} m bins")
    axes.grid(axis="y", alpha=0.3)
    legend = [Patch(color=colours["observed"], label="observed"),
              Patch(color=colours["partly observed"], label="partly observed")]
    if "unobserved" in statuses:
        legend.append(Patch(facecolor="none", edgecolor="#999999", hatch="//", label="not observed"))
    figure.legend(handles=legend, loc="outside upper right", ncols=len(legend), fontsize="small", frameon=False)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()
