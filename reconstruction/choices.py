"""The named choices of the reconstruction settings, in a module that imports nothing (``barnlab --help``)."""

ODOMETRY_METHODS = ("p2p", "hybrid", "intensity")
TRACKING_MODES = ("frame-to-model", "frame-to-frame")
MISSING_POLICIES = ("skip", "nearest")  # a frame without annotations: no mask, or the nearest annotated frame's
FRAME_SELECTIONS = ("all", "annotated")  # "labeled" is still accepted by the CLI, with a warning
DEVICES = ("cpu", "cuda")
RAYCAST_SURFACES = ("refined", "shifted", "plain")  # see reconstruction.raycast_surface and the tracker's doc
