"""Shared work in the window: claims the frame shown, shows other annotators' saves, says who has what open.

On SQLite, other processes' commits are noticed by checking ``PRAGMA data_version``
(one cheap statement, no file read) every :data:`POLL_MS`; the frame strip, the
shown frame's masks and the progress per person are then read again.

What the window has shown counts as seen (:meth:`Project.see_frame`): a frame once
it is on screen (after the event that showed it, so an undo that jumps to a frame
and changes it at once is checked against what was seen there before), and the
masks others saved once they are drawn. A change to a frame someone else changed
after that is refused (:class:`EditConflict`, the dialog with Reload).
"""

from __future__ import annotations

import time

from PySide6.QtCore import QObject, QSettings, QSocketNotifier, QTimer, Signal
from PySide6.QtWidgets import QInputDialog, QLineEdit, QWidget

from app.paths import user_data_dir
from labeling.claims import ClaimLedger, claimed_by_others, in_progress, leave_frame, open_frame, release_abandoned
from labeling.errors import BarnlabError
from labeling.project_changes import watch_changes
from labeling.project_team import EditConflict, PersonProgress, current_user

POLL_MS = 500  # how often other processes' commits are looked for: their masks show within 2 s
RENEW_S = 60.0  # prompting on a frame renews its claim at most this often (saving renews it each time)
USER_SETTING = "userName"


class TeamWatch(QObject):
    changed = Signal()  # others' claims, the shown frame's holder or the progress per person changed

    def __init__(self, editor, settings: QSettings, parent: QWidget | None = None):
        super().__init__(parent)
        self.editor, self.settings = editor, settings
        self.others: dict[int, str] = {}  # frames of the run open in someone else's window, with their names
        self.holder: str | None = None  # who holds the shown frame (None: nobody, or a read-only project)
        self.progress: list[PersonProgress] = []
        self._claimed: tuple[str, int] | None = None  # the frame this window holds
        self.ledger = ClaimLedger(user_data_dir() / "claims")  # so that a crashed window's claim is released
        self._renewed = time.monotonic()
        self._shown: tuple[str, int] | None = None
        self._changes = None  # the watcher of other sessions' commits (labeling.project_changes)
        self._notifier: QSocketNotifier | None = None  # on its socket, where it has one (PostgreSQL)
        self._frame_version: int | None = None  # the shown frame's, when its masks were last read
        self.timer = QTimer(self)
        self.timer.setInterval(POLL_MS)
        self.timer.timeout.connect(self.poll)
        self.timer.start()
        editor.projectChanged.connect(self._project_changed)
        editor.frameChanged.connect(self._frame_changed)
        editor.countsChanged.connect(self._refresh)
        editor.proposalChanged.connect(self._active)

    def user(self) -> str:
        return current_user(self.settings.value(USER_SETTING) or None)

    def ask_name(self) -> None:
        """Project -> Your name: the user name saved with each annotation and shown on claims."""
        name, ok = QInputDialog.getText(self.parent(), "Your name", "Name shown on your annotations and on the frames "
                                        "you have open:", QLineEdit.EchoMode.Normal, self.user())
        if ok and name.strip():
            self.set_user(name)

    def set_user(self, name: str) -> None:
        self.settings.setValue(USER_SETTING, name.strip())
        if self.editor.project is not None:
            self.leave()
            self.editor.project.user = self.user()
            self._shown = None
            self._frame_changed()

    def next_unlabeled(self) -> None:
        """Space: the next unlabeled frame that nobody else has open."""
        self.editor.go_next_unlabeled(self.others)

    def frame_note(self) -> str:
        """What the frame label adds about the shown frame: who else has it open."""
        project = self.editor.project
        return f"  ·  {in_progress(self.holder)}" if project and self.holder not in (None, project.user) else ""

    def _project_changed(self) -> None:
        self._claimed = self._shown = self.holder = None
        project = self.editor.project
        if project is not None:
            project.user = self.user()
            self._guarded(lambda: release_abandoned(project, self.ledger))
        self._watch()

    def _watch(self) -> None:
        """Watch the project for other sessions' commits: wait on the LISTEN socket (PostgreSQL), else poll."""
        if self._notifier is not None:
            self._notifier.setEnabled(False)
            self._notifier.deleteLater()
        if self._changes is not None:
            self._changes.close()
        self._changes = self._notifier = None
        project = self.editor.project
        if project is not None:
            self._changes = self._guarded(lambda: watch_changes(project))
        if self._changes is not None and self._changes.fileno() is not None:
            self._notifier = QSocketNotifier(self._changes.fileno(), QSocketNotifier.Type.Read, self)
            self._notifier.activated.connect(self.poll)
            self.timer.stop()
        else:  # SQLite's data_version, or retrying a lost connection
            self.timer.start()

    def _frame_changed(self) -> None:
        e = self.editor
        where = (e.run.name, e.index) if e.project is not None and e.run is not None and e.index is not None else None
        if where == self._shown:
            return
        leaving, self._claimed = self._claimed, None
        self._shown, self.holder = where, None
        if where is None:
            self._guarded(lambda: e.project is not None and leaving and leave_frame(e.project, *leaving, self.ledger))
        else:
            self._hold(self._guarded(lambda: open_frame(e.project, *where, leaving=leaving, ledger=self.ledger)))
            self._frame_version = self._guarded(lambda: e.project.frame_version(*where)[0])
            project = e.project
            QTimer.singleShot(0, self, lambda: self._look(project, where))
        self._refresh()

    def _look(self, project, where: tuple[str, int]) -> None:
        """The frame is on screen: what it holds now counts as seen."""
        if self.editor.project is project and self._shown == where:
            self._guarded(lambda: project.see_frame(*where))

    def _hold(self, claim) -> None:
        self.holder = claim.user if claim else None
        self._claimed = self._shown if claim is not None and claim.user == self.editor.project.user else None
        self._renewed = time.monotonic()

    def _active(self) -> None:
        """The user works on the frame (prompts, strokes): keep its claim from expiring."""
        if self._claimed is not None and time.monotonic() - self._renewed > RENEW_S:
            self._hold(self._guarded(lambda: open_frame(self.editor.project, *self._claimed, ledger=self.ledger)))

    def leave(self) -> None:
        """Release the frame this window holds (when it shows another, opens another project or closes)."""
        if self._claimed is not None and self.editor.project is not None:
            self._guarded(lambda: leave_frame(self.editor.project, *self._claimed, self.ledger))
        self._claimed = None

    def reload(self, conflict: EditConflict) -> None:
        """Reload after a refused save: the frame counts as seen as it is now, its masks are read again; the
        pending prompts and proposal are kept, so the change can be made again."""
        e = self.editor
        if self._guarded(lambda: e.project.see_frame(conflict.run, conflict.frame_index)) is not None \
                and self._shown == (conflict.run, conflict.frame_index):
            e.annotations_changed(e.selected_id)

    def poll(self) -> None:
        """Read again what other processes committed since the last look (nothing when they committed none)."""
        project = self.editor.project
        if project is None:  # the window closed its project
            return
        if self._changes is None:
            self._watch()  # the connection was lost: try again
            return
        changed = self._guarded(self._changes.changed)
        if changed is None:  # the status bar says the connection is lost; the timer tries again
            self._changes.close()
            self._changes = None
            self.timer.start()
        if not changed or self._shown is None:
            return
        frame_version = self._guarded(lambda: project.frame_version(*self._shown)[0])
        if frame_version != self._frame_version:
            self._frame_version = frame_version
            self._guarded(lambda: project.see_frame(*self._shown))  # before reading: a newer save is not seen
            self.editor.annotations_changed(self.editor.selected_id)  # also reads the states and the progress
        else:
            self.editor.states_changed()
            self._refresh()

    def _refresh(self) -> None:
        e = self.editor
        if e.project is None or e.run is None:
            self.others, self.progress = {}, []
        else:
            self.others = self._guarded(lambda: claimed_by_others(e.project, e.run.name)) or {}
            self.progress = self._guarded(lambda: e.project.progress_by_person(e.run.name)) or []
            if self._shown is not None and self._claimed is None and not e.project.readonly:
                self._hold(self._guarded(lambda: open_frame(e.project, *self._shown, ledger=self.ledger)))  # let go
        self.changed.emit()

    def _guarded(self, read):
        """``read()``, or None after the status bar said why the project could not be read or written."""
        try:
            return read()
        except BarnlabError as exc:
            self.editor.message.emit(str(exc))
            return None
