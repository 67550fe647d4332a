"""The named choices of the core's settings, in a module that imports nothing (``barnlab --help`` lists them)."""

SOURCE_FORMATS = ("tum", "folders", "realsense", "video")  # labeling.sources.FORMATS
TUM_CAMERAS = ("tum-fr1", "tum-fr2", "tum-fr3")  # labeling.sources.tum.CAMERAS
SPLIT_MODES = ("blocks", "leave-one-run-out")
EXPORT_FORMATS = ("coco", "semantic")
DEMO_SIZES = ("small", "large")  # labeling.demo.render.SIZES
