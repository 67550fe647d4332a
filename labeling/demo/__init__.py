"""The built-in demo: a deterministic synthetic barn run with exact masks, ground-truth poses and feed volume.

``create_demo_project(folder)`` renders the run into a new project;
``exact_masks(run, index)`` gives a frame's true cow and silage masks;
``render_frame(DemoScene.build(seed), index, size)`` renders one frame in memory.
"""

from labeling.demo.demo_run import RUN_NAME, create_demo_project, exact_masks, read_labels, write_demo_run
from labeling.demo.render import SIZES, RenderedFrame, intrinsics, render_frame
from labeling.demo.scene import FPS, FRAME_COUNT, LABEL_STRIDE, SPEED, DemoScene, frames_for_length

__all__ = ["RUN_NAME", "SIZES", "FPS", "FRAME_COUNT", "LABEL_STRIDE", "SPEED", "DemoScene", "RenderedFrame",
           "create_demo_project", "exact_masks", "frames_for_length", "intrinsics", "read_labels", "render_frame",
           "write_demo_run"]
