"""A run reconstructed with and without its dynamic-object masks, ready to show side by side.

The 3D tab calls :func:`masked_vs_unmasked`; results come from the project's
cache (see :mod:`reconstruction.cache`) and are built there when missing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from labeling.errors import BarnlabError
from labeling.progress import Progress, silent
from reconstruction.cache import cached_result
from reconstruction.pipeline import reconstruct
from reconstruction.preview import Preview, class_colors, load_preview
from reconstruction.silage import camera_positions, measure_silage
from reconstruction.tracker import TrackerConfig
from reconstruction.volume import VolumeResult
from reconstruction.volume_profile import VolumeProfile, volume_profile

SIDES = ("masked", "unmasked")


@dataclass
class Comparison:
    """Both previews (masked first), their class colours and legends, the masked model's volume and its
    profile along the alley (or why none).

    ``class_colors[i]`` is None and ``legends[i]`` empty where the run's annotations cannot colour that model.
    """

    previews: list[Preview]
    class_colors: list[np.ndarray | None]
    legends: list[list[tuple[str, str]]]
    volume: VolumeResult | None
    volume_problem: str
    profile: VolumeProfile | None


def masked_vs_unmasked(project, run: str, config: TrackerConfig = TrackerConfig(),
                       mask_source: str = "annotations", missing: str = "skip", classes: Sequence[str] = ("cow",),
                       build: bool = True, progress: Progress = silent) -> Comparison | None:
    """Open the cached results of ``run`` masked by ``mask_source`` and unmasked; None when one is not cached.

    With ``build`` a missing result is reconstructed first (:func:`reconstruction.pipeline.reconstruct`);
    ``progress`` sees both reconstructions as one span of work and may raise
    :class:`labeling.errors.Cancelled` to stop.
    """
    stored = []
    for side, (spec, policy) in enumerate(((mask_source, missing), ("none", "skip"))):
        found = cached_result(project, run, config, spec, classes, policy)
        if found is None and build:
            def scaled(done: int, total: int, text: str, side: int = side) -> None:
                progress(side * total + done, 2 * total, f"{SIDES[side]}: {text}")

            found = reconstruct(project, run, config, spec, classes, policy, progress=scaled)
        if found is None:
            return None
        stored.append(found)
    progress(1, 1, "loading the models")
    truth = project.run(run).groundtruth
    previews = [load_preview(s, truth) for s in stored]
    colors, legends = [], []
    for result, preview in zip(stored, previews):
        try:
            c, legend = class_colors(project, run, result, preview.vertices)
        except BarnlabError:
            c, legend = None, []
        colors.append(c)
        legends.append(legend)
    volume, profile, problem = None, None, ""
    try:
        volume = measure_silage(project, run, stored[0])
        profile = volume_profile(volume, camera_positions(stored[0]), run)
    except BarnlabError as exc:
        problem = str(exc)
    return Comparison(previews, colors, legends, volume, problem, profile)
