"""The authoring canvas: the character drawn, posed and dragged with a pen or a mouse.

What a press does depends on the session's mode:
- draw: on empty canvas, a new joint (linked to the selected joint); on a joint, select it;
  dragged from a joint onto another, a link; dragged from a joint into empty canvas, the joint
  moves. The root tool makes the next joint clicked the root. Delete or a right-click removes
  the selected joint; a right-click on a link removes the link.
- pose: drag a joint (the root translates, an end effector solves IK with the pinned ones held,
  any other joint turns its link); click an end effector to pin or release it.
- perform: drag a joint to perform it directly (recorded when recording): drag the blue root
  to make the character travel over the limbs already recorded.
"""

from __future__ import annotations

import math

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QFont, QImage, QMouseEvent, QPainter, QPen, QTabletEvent
from PySide6.QtWidgets import QWidget

from penpuppet.gui.session import Session
from penpuppet.rig.kinematics import forward

INK = QColor(40, 44, 52)
ROOT = QColor(40, 110, 230)  # the paper draws the root blue
EFFECTOR = QColor(250, 160, 40)
PIN = QColor(120, 120, 130)
PROBLEM = QColor(220, 40, 60)
SELECTED = QColor(40, 180, 120)
GHOST = QColor(40, 110, 230, 70)
HIT_PX = 12  # how near a press must be to a joint to take it


class Canvas(QWidget):
    changed = Signal()  # an edit was made here
    selection = Signal(str)  # a joint was picked
    message = Signal(str)  # a line for the status bar

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.setMinimumSize(320, 240)
        self.setMouseTracking(True)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setAttribute(Qt.WidgetAttribute.WA_OpaquePaintEvent)
        self.root_tool = False
        self.selected: str | None = None
        self.preview = None  # a key's pose shown while the pen hovers over its block
        self._images: dict[str, QImage] = {}  # skin images by path, loaded once
        self._press: tuple[str | None, QPointF] | None = None
        self._dragging = False
        self._band: QPointF | None = None  # draw mode: the pointer while dragging a joint
        self._view: tuple[float, float, float] = (0.0, 0.0, 1.0)  # centre x, y, pixels per unit
        self._box: tuple[float, float, float, float] | None = None
        self.fit()

    # -- view ----------------------------------------------------------------------------------

    def fit(self) -> None:
        """Frames the character: as drawn and posed, and when performing everywhere the show
        takes it."""
        s = self.session
        pts = list(s.positions(s.pose).values()) if s.state.drawing.joints else []
        show = s.show
        if show is not None and show.duration > 0 and s.mode == "perform":
            for t in np.linspace(0.0, show.duration, 40):
                pts += [tuple(p) for p in forward(show.rig, show.composer.pose_at(float(t)))]
        if not pts:
            self._box = (-50.0, -50.0, 50.0, 50.0)
        else:
            xs, ys = [p[0] for p in pts], [p[1] for p in pts]
            pad = max(10.0, 0.1 * max(max(xs) - min(xs), max(ys) - min(ys)))
            self._box = (min(xs) - pad, min(ys) - pad, max(xs) + pad, max(ys) + pad)
        self._update_view()
        self.update()

    def _update_view(self) -> None:
        x0, y0, x1, y1 = self._box or (-50.0, -50.0, 50.0, 50.0)
        w, h = max(self.width(), 1), max(self.height(), 1)
        scale = min(w / max(x1 - x0, 1e-6), h / max(y1 - y0, 1e-6))
        self._view = ((x0 + x1) / 2, (y0 + y1) / 2, scale)

    def resizeEvent(self, event) -> None:
        self._update_view()
        super().resizeEvent(event)

    def to_screen(self, x: float, y: float) -> QPointF:
        cx, cy, k = self._view
        return QPointF(self.width() / 2 + (x - cx) * k, self.height() / 2 - (y - cy) * k)

    def to_rig(self, p: QPointF) -> tuple[float, float]:
        cx, cy, k = self._view
        return (cx + (p.x() - self.width() / 2) / k, cy - (p.y() - self.height() / 2) / k)

    def joint_at(self, p: QPointF, exclude: str | None = None) -> str | None:
        best, best_d = None, float(HIT_PX)
        for name, (x, y) in self._positions().items():
            if name == exclude:
                continue
            q = self.to_screen(x, y)
            d = math.hypot(q.x() - p.x(), q.y() - p.y())
            if d <= best_d:
                best, best_d = name, d
        return best

    def link_at(self, p: QPointF) -> tuple[str, str] | None:
        """The link whose line passes within the hit distance of ``p``, nearest first."""
        pos = self._positions()
        best, best_d = None, float(HIT_PX)
        for a, b in self.session.state.drawing.links:
            if a not in pos or b not in pos:
                continue
            qa, qb = self.to_screen(*pos[a]), self.to_screen(*pos[b])
            dx, dy = qb.x() - qa.x(), qb.y() - qa.y()
            length2 = dx * dx + dy * dy or 1e-9
            t = max(0.0, min(1.0, ((p.x() - qa.x()) * dx + (p.y() - qa.y()) * dy) / length2))
            d = math.hypot(qa.x() + t * dx - p.x(), qa.y() + t * dy - p.y())
            if d <= best_d:
                best, best_d = (a, b), d
        return best

    def _positions(self) -> dict[str, tuple[float, float]]:
        s = self.session
        pose = self.preview if self.preview is not None else s.shown_pose()
        return s.positions(pose) if s.rig is not None else s.positions()

    # -- drawing -------------------------------------------------------------------------------

    def paintEvent(self, event) -> None:
        s = self.session
        painter = QPainter(self)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        painter.fillRect(self.rect(), Qt.GlobalColor.white)
        pos = self._positions()
        d = s.state.drawing
        rig = s.rig
        unit = max(2.0, min(14.0, self._view[2] * (rig.mean_link_length if rig else 20.0) * 0.1))
        marks = s.marks() if rig is None else []
        bad_links = {frozenset(link) for m in marks for link in m.links}
        bad_joints = {j for m in marks for j in m.joints}
        if s.state.skins and rig is not None and self.preview is None:
            self._draw_skins(painter, pos)
        for a, b in d.links:
            if a not in pos or b not in pos:
                continue
            colour = PROBLEM if frozenset((a, b)) in bad_links else INK
            if self.preview is not None:
                colour = GHOST  # a key's pose, previewed: not the one being edited
            painter.setPen(QPen(colour, unit, Qt.PenStyle.SolidLine, Qt.PenCapStyle.RoundCap))
            painter.drawLine(self.to_screen(*pos[a]), self.to_screen(*pos[b]))
        pinned = s.state.pinned
        radius = unit * 0.9
        for j in d.joints:
            if j.name not in pos:
                continue
            c = self.to_screen(*pos[j.name])
            if (rig is not None and j.name == rig.root) or (rig is None and j.name == d.root):
                fill = ROOT
            elif rig is not None and rig.is_effector(j.name):
                fill = EFFECTOR
            else:
                fill = QColor(Qt.GlobalColor.white)
            outline = PROBLEM if j.name in bad_joints else INK
            if j.name == self.selected and s.mode == "draw":
                outline = SELECTED
            painter.setPen(QPen(outline, max(1.5, unit / 4)))
            painter.setBrush(fill)
            painter.drawEllipse(c, radius, radius)
            if j.name in pinned:
                r = radius * 1.7
                painter.setBrush(Qt.BrushStyle.NoBrush)
                painter.setPen(QPen(PIN, max(1.5, unit / 4)))
                painter.drawRect(QRectF(c.x() - r, c.y() - r, 2 * r, 2 * r))
        if self._band is not None and self._press is not None and self._press[0] in pos:
            start = self.to_screen(*pos[self._press[0]])  # draw mode: where the drag goes
            painter.setPen(QPen(SELECTED, max(1.5, unit / 3), Qt.PenStyle.DashLine))
            painter.setBrush(Qt.BrushStyle.NoBrush)
            painter.drawLine(start, self._band)
            painter.drawEllipse(self._band, radius, radius)
        if marks:
            self._draw_marks(painter, pos, marks)
        painter.end()

    def _draw_marks(self, painter: QPainter, pos, marks) -> None:
        painter.setFont(QFont(self.font().family(), 10))
        y = 22
        for m in marks:
            anchor = next((pos[j] for j in m.joints if j in pos), None)
            text = m.message
            if anchor is not None:
                p = self.to_screen(*anchor)
                painter.setPen(PROBLEM)
                painter.drawText(QPointF(p.x() + 12, p.y() - 12), text)
            else:
                painter.setPen(PROBLEM)
                painter.drawText(QPointF(12, y), text)
                y += 18

    def forget_images(self) -> None:
        self._images.clear()

    def image(self, path: str) -> QImage:
        """A skin's image (PNG, or SVG at its own size), loaded once; null if unreadable.
        Through the loader the exports and ``check`` use: bounded in size, an SVG with no text,
        fonts or other files (Qt's own loader would follow an SVG's external references)."""
        if path not in self._images:
            from penpuppet.render import load_skin_image  # Pillow: only once a skin is drawn

            img, _ = load_skin_image(path)
            if img is None:
                self._images[path] = QImage()
            else:
                rgba = img.convert("RGBA")
                data = rgba.tobytes()
                q = QImage(
                    data, rgba.width, rgba.height, 4 * rgba.width, QImage.Format.Format_RGBA8888
                )
                self._images[path] = q.copy()  # its own pixels: `data` goes away
        return self._images[path]

    def _draw_skins(self, painter: QPainter, pos) -> None:
        """Each image in its bone's frame: origin at the parent joint, x along the bone."""
        painter.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform)
        k = self._view[2]
        for skin in sorted(self.session.state.skins, key=lambda x: x.order):
            a, b = skin.link
            path = self.session.image_path(skin)
            image = self.image(str(path)) if path is not None else None
            if a not in pos or b not in pos or image is None or image.isNull():
                continue
            (ax, ay), (bx, by) = pos[a], pos[b]
            painter.save()
            painter.translate(self.to_screen(ax, ay))
            painter.rotate(-math.degrees(math.atan2(by - ay, bx - ax)))  # y is down on screen
            painter.translate(skin.offset[0] * k, -skin.offset[1] * k)
            painter.rotate(-skin.rotation)
            painter.scale(k * skin.scale, k * skin.scale)
            painter.drawImage(QPointF(-image.width() / 2, -image.height() / 2), image)
            painter.restore()

    # -- input ---------------------------------------------------------------------------------

    def mousePressEvent(self, e: QMouseEvent) -> None:
        self.setFocus()
        self._press_at(e.position(), e.button())

    def mouseMoveEvent(self, e: QMouseEvent) -> None:
        if e.buttons() & Qt.MouseButton.LeftButton:
            self._move_to(e.position(), 1.0)

    def mouseReleaseEvent(self, e: QMouseEvent) -> None:
        if e.button() == Qt.MouseButton.LeftButton:
            self._release_at(e.position())

    def tabletEvent(self, e: QTabletEvent) -> None:
        t = e.type()
        if t == QTabletEvent.Type.TabletPress:
            self._press_at(e.position(), Qt.MouseButton.LeftButton)
        elif t == QTabletEvent.Type.TabletMove and e.pressure() > 0:
            self._move_to(e.position(), e.pressure(), (e.xTilt(), e.yTilt()))
        elif t == QTabletEvent.Type.TabletRelease:
            self._release_at(e.position())
        e.accept()  # no synthesized mouse events after it

    def _press_at(self, p: QPointF, button) -> None:
        s = self.session
        joint = self.joint_at(p)
        if button == Qt.MouseButton.RightButton:  # draw mode: remove a joint, or a link
            link = self.link_at(p) if joint is None else None
            if s.mode == "draw" and joint is not None:
                s.remove_joint(joint)
                self.selected = None
                self.changed.emit()
            elif s.mode == "draw" and link is not None:
                s.remove_link(link)
                self.message.emit(f"unlinked {link[0]} - {link[1]}")
                self.changed.emit()
            return
        if button != Qt.MouseButton.LeftButton:
            return
        self._press = (joint, p)
        self._dragging = False
        if s.mode == "draw":
            if self.root_tool and joint is not None:
                s.set_root(joint)
                self.root_tool = False
                self.message.emit(f"{joint} is the root")
                self.changed.emit()
                self._press = None
            elif joint is None:
                self.selected = s.add_joint(*self.to_rig(p), link_from=self.selected)
                self._press = None
                self.changed.emit()
            else:
                self.selected = joint
                self.selection.emit(joint)
                self.update()
        elif joint is not None:
            self.selected = joint  # the joint the skin controls work on, too
            self.selection.emit(joint)
            if s.mode == "pose":
                s.begin_drag()  # one edit however long the drag (performing edits nothing)

    def _move_to(self, p: QPointF, pressure: float, tilt=(0.0, 0.0)) -> None:
        if self._press is None:
            return
        joint, start = self._press
        if not self._dragging and math.hypot(p.x() - start.x(), p.y() - start.y()) < 3:
            return
        self._dragging = True
        s = self.session
        if joint is None:
            return
        point = self.to_rig(p)
        if s.mode == "draw":
            self._band = p  # shown as a line; on release a link, or the joint's new place
        elif s.mode == "pose":
            s.drag_joint(joint, point)
        else:
            s.perform(point[0], point[1], pressure, 1, tilt, joint=joint)
        self.update()

    def _release_at(self, p: QPointF) -> None:
        if self._press is None:
            return
        joint, _ = self._press
        s = self.session
        self._press = None
        if s.mode == "draw":
            self._band = None
            target = self.joint_at(p, exclude=joint)
            if self._dragging and joint is not None and target is not None:
                if s.add_link(joint, target):
                    self.message.emit(f"linked {joint} - {target}")
                self.selected = target
            elif self._dragging and joint is not None:
                s.move_joint(joint, *self.to_rig(p))
        elif s.mode == "pose":
            s.end_drag()
            rig = s.rig
            if (
                not self._dragging
                and joint is not None
                and rig is not None
                and rig.is_effector(joint)
            ):
                held = s.toggle_pin(joint)
                self.message.emit(f"{joint} {'pinned' if held else 'released'}")
        else:
            s.lift()
        self._dragging = False
        self.changed.emit()
        self.update()

    def keyPressEvent(self, e) -> None:
        s = self.session
        delete = e.key() in (Qt.Key.Key_Delete, Qt.Key.Key_Backspace)
        if delete and s.mode == "draw" and self.selected is not None:
            s.remove_joint(self.selected)
            self.selected = None
            self.changed.emit()
            self.update()
            return
        super().keyPressEvent(e)
