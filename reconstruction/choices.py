"""The named choices of the reconstruction settings, in a module that imports nothing (``barnlab --help``)."""

ODOMETRY_METHODS = ("p2p", "hybrid", "intensity")
TRACKING_MODES = ("frame-to-model", "frame-to-frame")
MISSING_POLICIES = ("skip", "nearest")  # a frame without annotations: no mask, or the nearest annotated frame's
FRAME_SELECTIONS = ("all", "annotated")  # "labeled" is still accepted by the CLI, with a warning
DEVICES = ("cpu", "cuda")
RAYCAST_SURFACES = ("refined", "shifted", "plain")  # see reconstruction.raycast_surface and the tracker's doc
ALLEY_TRACK_WEIGHT = 30.0  # TrackerConfig.track_min_weight for a robot's pass along an alley
CAMERA_PATHS = {"along an alley (a robot's pass)": ALLEY_TRACK_WEIGHT, "anywhere (hand-held)": 0.0}  # GUI choices
