"""The labeling canvas: a QGraphicsView with the frame, mask overlays, the proposal and the prompts.

It turns mouse input into image-pixel prompts, boxes and brush strokes (signals); it never
edits masks itself.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QBrush, QColor, QImage, QPainter, QPainterPath, QPen, QPixmap, QPolygonF
from PySide6.QtWidgets import (QGraphicsEllipseItem, QGraphicsItem, QGraphicsItemGroup, QGraphicsPathItem,
                               QGraphicsPixmapItem, QGraphicsRectItem, QGraphicsScene, QGraphicsView)

from labeling.segmenters.base import Prompts

TOOLS = ("points", "box", "brush", "eraser")
DRAG_THRESHOLD = 6  # screen pixels before a points-tool press becomes a box


def to_qimage(array: np.ndarray) -> QImage:
    """Wrap an H×W×3 RGB or H×W×4 RGBA uint8 array in a QImage (copied, so the array may go)."""
    array = np.ascontiguousarray(array)
    h, w = array.shape[:2]
    fmt = QImage.Format.Format_RGBA8888 if array.shape[2] == 4 else QImage.Format.Format_RGB888
    return QImage(array.data, w, h, array.strides[0], fmt).copy()


class Canvas(QGraphicsView):
    pointAdded = Signal(float, float, bool)  # x, y, positive
    boxDrawn = Signal(float, float, float, float)  # x0, y0, x1, y1
    strokeDrawn = Signal(list, bool)  # [(x, y), ...], erase
    hovered = Signal(float, float)  # image pixel under the cursor
    left = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setScene(QGraphicsScene(self))
        self.setRenderHint(QPainter.RenderHint.Antialiasing)
        self.setTransformationAnchor(QGraphicsView.ViewportAnchor.AnchorUnderMouse)
        self.setResizeAnchor(QGraphicsView.ViewportAnchor.AnchorViewCenter)
        self.setBackgroundBrush(QColor("#1e1f22"))
        self.setMouseTracking(True)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.tool = "points"
        self.radius = 8
        self._fitted = True
        self._image = QGraphicsPixmapItem()
        self._overlay = QGraphicsPixmapItem()
        self._hover = QGraphicsPixmapItem()  # the outline of the mask under the cursor
        self._proposal = QGraphicsPathItem()
        self._prompts = QGraphicsItemGroup()
        self._rubber = QGraphicsRectItem()
        self._rubber.setPen(_cosmetic_pen("#ffd400", 1.5, Qt.PenStyle.DashLine))
        self._rubber.hide()
        self._stroke = QGraphicsPathItem()
        self._cursor = QGraphicsEllipseItem()
        self._cursor.setPen(_cosmetic_pen("#ffffff", 1.2))
        self._cursor.hide()
        for z, item in enumerate((self._image, self._overlay, self._hover, self._proposal, self._stroke, self._prompts,
                                  self._rubber, self._cursor)):
            item.setZValue(z)
            self.scene().addItem(item)
        self._press: QPointF | None = None  # scene position of a left press
        self._press_view = None
        self._pan_from = None
        self._stroke_points: list[tuple[float, float]] = []
        self._erasing = False

    # ----- content -------------------------------------------------------

    def set_image(self, rgb: np.ndarray | None) -> None:
        first = self._image.pixmap().isNull()
        pixmap = QPixmap() if rgb is None else QPixmap.fromImage(to_qimage(rgb))
        size_changed = pixmap.size() != self._image.pixmap().size()
        self._image.setPixmap(pixmap)
        self.scene().setSceneRect(QRectF(pixmap.rect()))
        if first or size_changed:
            self.fit()

    def set_overlay(self, rgba: np.ndarray | None) -> None:
        self._overlay.setPixmap(QPixmap() if rgba is None else QPixmap.fromImage(to_qimage(rgba)))

    def set_hover(self, rgba: np.ndarray | None) -> None:
        self._hover.setPixmap(QPixmap() if rgba is None else QPixmap.fromImage(to_qimage(rgba)))

    def set_overlay_visible(self, visible: bool) -> None:
        self._overlay.setVisible(visible)
        self._hover.setVisible(visible)

    def set_proposal(self, polygons: list[np.ndarray], color: str) -> None:
        """Draw the pending proposal: dashed outline and a hatched fill, unlike accepted masks."""
        path = QPainterPath()
        path.setFillRule(Qt.FillRule.OddEvenFill)
        for polygon in polygons:
            path.addPolygon(QPolygonF([QPointF(x + 0.5, y + 0.5) for x, y in polygon]))
            path.closeSubpath()
        self._proposal.setPath(path)
        self._proposal.setPen(_cosmetic_pen("#ffffff", 2.0, Qt.PenStyle.DashLine))
        fill = QColor(color)
        fill.setAlpha(200)
        brush = QBrush(fill, Qt.BrushStyle.BDiagPattern)
        brush.setTransform(self.transform().inverted()[0])  # keep the hatch spacing in screen pixels
        self._proposal.setBrush(brush)

    def set_prompts(self, prompts: Prompts) -> None:
        for item in self._prompts.childItems():
            self._prompts.removeFromGroup(item)
            self.scene().removeItem(item)
        for points, color in ((prompts.positive, "#2ecc40"), (prompts.negative, "#ff4136")):
            for x, y in points:
                dot = QGraphicsEllipseItem(-5, -5, 10, 10)  # screen pixels, whatever the zoom
                dot.setFlag(QGraphicsItem.GraphicsItemFlag.ItemIgnoresTransformations)
                dot.setPos(x, y)
                dot.setBrush(QColor(color))
                dot.setPen(_cosmetic_pen("#ffffff", 1.5))
                self._prompts.addToGroup(dot)
        if prompts.box is not None:
            x0, y0, x1, y1 = prompts.box
            box = QGraphicsRectItem(QRectF(x0, y0, x1 - x0, y1 - y0))
            box.setPen(_cosmetic_pen("#ffd400", 2.0))
            self._prompts.addToGroup(box)

    def set_tool(self, tool: str) -> None:
        self.tool = tool
        self._cursor.setVisible(tool in ("brush", "eraser") and self.underMouse())
        self.viewport().setCursor(Qt.CursorShape.BlankCursor if tool in ("brush", "eraser")
                                  else Qt.CursorShape.CrossCursor)

    def set_radius(self, radius: int) -> None:
        self.radius = radius
        self._move_cursor(self._cursor.rect().center())

    def fit(self) -> None:
        """Show the whole frame; it stays fitted when the view is resized, until the user zooms."""
        self._fitted = True
        if not self._image.pixmap().isNull():
            self.fitInView(self._image, Qt.AspectRatioMode.KeepAspectRatio)
            self._update_smoothing()

    def zoom(self, factor: float) -> None:
        self._fitted = False
        self.scale(factor, factor)
        self._update_smoothing()

    def resizeEvent(self, event) -> None:
        super().resizeEvent(event)
        if self._fitted:
            self.fit()

    def _update_smoothing(self) -> None:
        """Smooth scaling when zoomed out, sharp pixels when zoomed in (to see where the mask border is)."""
        sharp = self.transform().m11() >= 3
        mode = Qt.TransformationMode.FastTransformation if sharp else Qt.TransformationMode.SmoothTransformation
        for item in (self._image, self._overlay, self._hover):
            item.setTransformationMode(mode)

    # ----- mouse ---------------------------------------------------------

    def wheelEvent(self, event) -> None:
        self.zoom(1.25 ** (event.angleDelta().y() / 120))

    def mousePressEvent(self, event) -> None:
        pos = self.mapToScene(event.position().toPoint())
        button, mods = event.button(), event.modifiers()
        if button == Qt.MouseButton.MiddleButton or (button == Qt.MouseButton.LeftButton
                                                     and mods & Qt.KeyboardModifier.ControlModifier):
            self._pan_from = event.position()
            self.viewport().setCursor(Qt.CursorShape.ClosedHandCursor)
        elif self.tool in ("brush", "eraser") and button in (Qt.MouseButton.LeftButton, Qt.MouseButton.RightButton):
            self._erasing = (self.tool == "eraser") != (button == Qt.MouseButton.RightButton)
            self._stroke_points = [(pos.x(), pos.y())]
            self._draw_stroke()
        elif button == Qt.MouseButton.RightButton and self.tool == "points":
            self.pointAdded.emit(pos.x(), pos.y(), False)
        elif button == Qt.MouseButton.LeftButton:
            self._press, self._press_view = pos, event.position()

    def mouseMoveEvent(self, event) -> None:
        pos = self.mapToScene(event.position().toPoint())
        self.hovered.emit(pos.x(), pos.y())
        self._move_cursor(pos)
        if self._pan_from is not None:
            delta = event.position() - self._pan_from
            self._pan_from = event.position()
            self.horizontalScrollBar().setValue(self.horizontalScrollBar().value() - int(delta.x()))
            self.verticalScrollBar().setValue(self.verticalScrollBar().value() - int(delta.y()))
        elif self._stroke_points:
            self._stroke_points.append((pos.x(), pos.y()))
            self._draw_stroke()
        elif self._press is not None and self._is_box_drag(event.position()):
            self._rubber.setRect(QRectF(self._press, pos).normalized())
            self._rubber.show()

    def mouseReleaseEvent(self, event) -> None:
        pos = self.mapToScene(event.position().toPoint())
        if self._pan_from is not None:
            self._pan_from = None
            self.set_tool(self.tool)
        elif self._stroke_points:
            points, self._stroke_points = self._stroke_points, []
            self._stroke.setPath(QPainterPath())
            self.strokeDrawn.emit(points, self._erasing)
        elif self._press is not None:
            start, self._press = self._press, None
            self._rubber.hide()
            if self._is_box_drag(event.position()):
                rect = QRectF(start, pos).normalized()
                self.boxDrawn.emit(rect.left(), rect.top(), rect.right(), rect.bottom())
            elif self.tool == "points":
                positive = not event.modifiers() & Qt.KeyboardModifier.ShiftModifier
                self.pointAdded.emit(pos.x(), pos.y(), positive)

    def enterEvent(self, event) -> None:
        self._cursor.setVisible(self.tool in ("brush", "eraser"))
        super().enterEvent(event)

    def leaveEvent(self, event) -> None:
        self._cursor.hide()
        self.left.emit()
        super().leaveEvent(event)

    def _is_box_drag(self, view_pos) -> bool:
        if self.tool == "box":
            return True
        delta = view_pos - self._press_view
        return self.tool == "points" and max(abs(delta.x()), abs(delta.y())) > DRAG_THRESHOLD

    def _move_cursor(self, pos: QPointF) -> None:
        r = self.radius
        self._cursor.setRect(QRectF(pos.x() - r, pos.y() - r, 2 * r, 2 * r))

    def _draw_stroke(self) -> None:
        path = QPainterPath(QPointF(*self._stroke_points[0]))
        for point in self._stroke_points[1:]:
            path.lineTo(QPointF(*point))
        color = QColor("#000000" if self._erasing else "#ffffff")
        color.setAlpha(110)
        pen = QPen(color, 2 * self.radius, Qt.PenStyle.SolidLine, Qt.PenCapStyle.RoundCap, Qt.PenJoinStyle.RoundJoin)
        self._stroke.setPen(pen)
        self._stroke.setPath(path if len(self._stroke_points) > 1 else _dot(self._stroke_points[0]))


def _dot(point: tuple[float, float]) -> QPainterPath:
    path = QPainterPath(QPointF(*point))
    path.lineTo(QPointF(point[0] + 0.01, point[1]))
    return path


def _cosmetic_pen(color: str, width: float, style=Qt.PenStyle.SolidLine) -> QPen:
    pen = QPen(QColor(color), width, style)
    pen.setCosmetic(True)
    return pen
