"""The window's status bar: pointer position, mask choice, background work (with Cancel), segmenter, embeddings."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QLabel, QProgressBar, QPushButton, QStatusBar

from app.actions import BY_ID
from labeling.project_team import PersonProgress
from labeling.segmenters.base import Proposal, Segmenter


class StatusWidgets:
    """The permanent widgets of ``bar``; ``cancel`` is called by the Cancel button of the background work."""

    def __init__(self, bar: QStatusBar, cancel):
        self.position_label = QLabel()
        self.position_label.setMinimumWidth(260)
        self.segmenter_label = QLabel("Segmenter: loading…")
        self.choice_label = QLabel()  # which of the segmenter's masks for these prompts is shown
        self.choice_label.hide()
        self.embedding_bar = QProgressBar()
        self.embedding_bar.setFixedWidth(330)
        self.embedding_bar.setFormat("Embeddings %v/%m")
        self.embedding_bar.setRange(0, 1)
        self.embedding_bar.hide()
        self.team_label = QLabel()  # who you are, and the frames each annotator has labeled in this run
        self.busy_label = QLabel()
        self.busy_bar = QProgressBar()
        self.busy_bar.setFixedWidth(140)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        self.cancel_button.clicked.connect(cancel)
        for widget in (self.busy_label, self.busy_bar, self.cancel_button):
            widget.hide()
        for widget in (self.choice_label, self.position_label, self.busy_label, self.busy_bar, self.cancel_button,
                       self.team_label, self.segmenter_label, self.embedding_bar):
            bar.addPermanentWidget(widget)

    def show_choice(self, proposal: Proposal | None) -> None:
        offered = proposal is not None and proposal.choices > 1
        self.choice_label.setVisible(offered)
        if offered:
            keys = BY_ID["edit.next_choice"].keys[0]
            self.choice_label.setText(f"mask {proposal.choice + 1} of {proposal.choices} ({keys}: next)")

    def show_embeddings(self, done: int, total: int, rate: str) -> None:
        self.embedding_bar.setVisible(total > 0)
        self.embedding_bar.setMaximum(max(total, 1))
        self.embedding_bar.setValue(done)
        self.embedding_bar.setFormat(f"Embeddings %v/%m · {rate}" if rate and done < total else "Embeddings %v/%m")
        self.embedding_bar.setToolTip(f"{done} of {total} labeling frames of the run have a cached embedding")

    def show_team(self, user: str | None, progress: list[PersonProgress]) -> None:
        self.team_label.setVisible(user is not None)
        frames = "  ·  ".join(f"{p.user} {p.frames}" for p in progress)
        self.team_label.setText(f"You: {user}" + (f"  ·  frames labeled: {frames}" if frames else ""))
        self.team_label.setToolTip("\n".join(p.describe() for p in progress) or "nobody has labeled this run yet")

    def show_busy(self, text: str, done: int, total: int) -> None:
        working = total != 0
        for widget in (self.busy_label, self.busy_bar, self.cancel_button):
            widget.setVisible(working)
        if working:
            self.busy_label.setText(text)
            self.busy_bar.setRange(0, max(total, 0))  # (0, 0): a busy indicator until progress arrives
            self.busy_bar.setValue(done)

    def show_segmenter(self, segmenter: Segmenter | None) -> None:
        if segmenter is None:
            self.segmenter_label.setText("Segmenter: none")
            return
        self.segmenter_label.setText(f"Segmenter: {segmenter.name} · {segmenter.provider}")
        self.segmenter_label.setToolTip(segmenter.describe())
