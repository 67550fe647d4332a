"""The Label tab's Propagate (G): this frame's masks carried to the next labeling frame in the background."""

from __future__ import annotations

from app.undo_commands import PropagationCommand
from labeling.project import Project
from labeling.propagation import Propagated, propagate


def propagate_next(editor) -> None:
    """Propagate the editor's current frame to the next labeling frame of its run, then show that frame."""
    if editor.index is None or not editor.annotations:
        editor.message.emit("This frame has no annotations to propagate")
        return
    if editor.jobs.busy():
        editor.message.emit("A background job is still running")
        return
    position = editor.order.index(editor.index)
    if position + 1 >= len(editor.order):
        editor.message.emit("This is the last frame of the run")
        return
    folder, run_name, start, target = editor.project.location, editor.run.name, editor.index, editor.order[position + 1]
    segmenter_name, models_dir = editor.segmenter_name, editor.models_dir
    user, seen = editor.project.user, editor.project.seen_version(run_name, target)

    def job(_progress):
        from reconstruction.odometry import relative_pose  # loads Open3D: only when propagating

        with Project.open(folder) as project:  # the window's session, on a connection of the job's own
            project.user = user
            project.see_frame(run_name, target, seen)  # a change someone else made since is not replaced
            made = propagate(project, run_name, start, target, segmenter_name=segmenter_name,
                             models_dir=models_dir, estimate_pose=relative_pose)
            return made, project.seen_version(run_name, target)

    text = f"Propagate frame {start} → {target}"
    editor.run_job(job, text, lambda result: _propagated(editor, run_name, target, *result, text))


def _propagated(editor, run_name: str, target: int, made: Propagated, version: int, text: str) -> None:
    editor.project.see_frame(run_name, target, version)  # what the job wrote is this window's own change
    editor.show_frame(run_name, target)
    editor.undo_stack.push(PropagationCommand(editor, made.created, made.replaced, text))
    editor.message.emit(f"{text}: {made.describe()}")
