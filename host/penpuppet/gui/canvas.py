"""The authoring canvas: the character drawn, posed and dragged with a pen or a mouse.

What a press does depends on the session's mode:
- draw: on empty canvas, a new joint, linked to the selected joint (a dashed rubber band shows
  that link before the click) and then selected, so clicks make a chain; with nothing selected
  (Esc) a joint on its own (the first joint starts a chain). On a joint, select it; dragged onto
  another joint, a link; into empty canvas, the joint moves. The root tool makes the next joint
  clicked the root. Delete or a right-click removes the joint; a right-click on a link, the link.
- pose: drag a joint (the root translates, an end effector solves IK with the pinned ones held,
  any other joint turns its link); click an end effector to pin or release it.
- perform: drag a joint to perform it directly (recorded when recording): drag the blue root
  to make the character travel over the limbs already recorded.
But in perform, a double-click (or two pen taps) on a joint names it, and the selected joint's
skin has handles: the square moves it, a corner scales it, the knob turns it (a drag one edit).
The camera (``view``) moves only when asked: Fit frames the character and everywhere the show
takes it, the wheel zooms about the pointer, the middle button or Space-drag pans (Space
tapped without a drag is still play and pause).
"""

from __future__ import annotations

import math
import time

import numpy as np
from PySide6.QtCore import QEvent, QPointF, Qt, Signal
from PySide6.QtGui import QImage, QKeyEvent, QMouseEvent, QTabletEvent, QWheelEvent
from PySide6.QtWidgets import QApplication, QWidget

from penpuppet.gui.canvas_paint import load_image, paint
from penpuppet.gui.name_editor import NameEditor
from penpuppet.gui.session import Session
from penpuppet.gui.skin_handles import DRAGS, SkinBox, skin_box
from penpuppet.gui.view import EMPTY_BOX, View, box_around
from penpuppet.rig.kinematics import forward
from penpuppet.rig.pose import Pose
from penpuppet.show.model import Skin

HIT_PX = 12  # how near a press must be to a joint to take it
HANDLE_PX = 8  # and to a skin's handle
WHEEL_STEP = 1.25  # zoom per notch of the wheel


class Canvas(QWidget):
    changed = Signal()  # an edit was made here
    selection = Signal(str)  # a joint was picked
    message = Signal(str)  # a line for the status bar
    play_pause = Signal()  # Space tapped over the canvas (held and dragged, it pans)

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.setMinimumSize(320, 240)
        self.setMouseTracking(True)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setAttribute(Qt.WidgetAttribute.WA_OpaquePaintEvent)
        self.root_tool = False
        self.selected: str | None = None
        self.hover: str | None = None  # the joint under the pointer
        self.preview: Pose | None = None  # a key's pose shown while the pen hovers over its block
        self.skeleton = True  # bones and joints drawn over the skins (View menu)
        self.renaming: str | None = None  # the joint whose name is being edited
        self.view = View(self.width(), self.height())
        self._images: dict[str, QImage] = {}  # skin images by path, loaded once
        self.scaled_images: dict[tuple[str, int, int], QImage] = {}  # and at the zoom
        self._press: tuple[str | None, QPointF] | None = None
        self._dragging = False
        self._band: QPointF | None = None  # draw mode: the pointer while dragging a joint
        self._pointer: QPointF | None = None  # the pointer over the canvas, no button down
        self._pan: QPointF | None = None  # a pan going on: where the pointer was
        self._space = False  # Space held down over the canvas
        self._space_panned = False  # and the view panned with it
        self._skin_drag: tuple[str, str, Skin, SkinBox, tuple[float, float]] | None = None
        self._editor: NameEditor | None = None
        self._last_tap: tuple[str, float] | None = None  # the pen's last tap on a joint
        self.fit()

    # -- the camera ----------------------------------------------------------------------------

    def fit(self) -> None:
        """Frames the character: as drawn and posed, and everywhere the show takes it."""
        s = self.session
        pts = list(self.positions().values()) if s.state.drawing.joints else []
        show = s.show
        if show is not None:
            pts += list(s.positions(s.pose).values())
            if show.duration > 0:
                for t in np.linspace(0.0, show.duration, 40):
                    pose = show.composer.pose_at(float(t))
                    pts += [(float(x), float(y)) for x, y in forward(show.rig, pose)]
        self.view.fit(box_around(pts) if pts else EMPTY_BOX)
        self.update()

    def resizeEvent(self, event) -> None:
        self.view.resize(self.width(), self.height())
        super().resizeEvent(event)

    def to_screen(self, x: float, y: float) -> QPointF:
        return QPointF(*self.view.to_screen(x, y))

    def to_rig(self, p: QPointF) -> tuple[float, float]:
        return self.view.to_rig(p.x(), p.y())

    def wheelEvent(self, e: QWheelEvent) -> None:
        steps = e.angleDelta().y() / 120 or e.pixelDelta().y() / 40
        if steps:
            p = e.position()
            self.view.zoom_at(p.x(), p.y(), WHEEL_STEP**steps)
            self.update()
        e.accept()

    # -- what is where -------------------------------------------------------------------------

    def joint_at(self, p: QPointF, exclude: str | None = None) -> str | None:
        best, best_d = None, float(HIT_PX)
        for name, (x, y) in self.positions().items():
            if name == exclude:
                continue
            q = self.to_screen(x, y)
            d = math.hypot(q.x() - p.x(), q.y() - p.y())
            if d <= best_d:
                best, best_d = name, d
        return best

    def link_at(self, p: QPointF) -> tuple[str, str] | None:
        """The link whose line passes within the hit distance of ``p``, nearest first."""
        pos = self.positions()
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

    def positions(self) -> dict[str, tuple[float, float]]:
        s = self.session
        pose = self.preview if self.preview is not None else s.shown_pose()
        return s.positions(pose) if s.rig is not None else s.positions()

    def skeleton_shown(self) -> bool:
        """Bones and joints are drawn unless hidden over skins (never while drawing)."""
        s = self.session
        return self.skeleton or s.mode == "draw" or not s.state.skins

    def band(self) -> tuple[str | None, QPointF | None]:
        """Draw mode: the link being dragged, or the one the next click makes."""
        if self.session.mode != "draw":
            return None, None
        if self._band is not None and self._press is not None:
            return self._press[0], self._band
        if self._press is None and self.hover is None and not self.root_tool:
            return self.selected, self._pointer
        return None, None

    def selected_skin(self) -> tuple[Skin, QImage] | None:
        """The selected joint's skin and its image, when it has handles (not performing)."""
        s = self.session
        if self.selected is None or s.mode == "perform" or s.rig is None:
            return None
        skin = s.skin_of(self.selected)
        path = s.image_path(skin) if skin is not None else None
        if skin is None or path is None:
            return None
        image = self.image(str(path))
        return None if image.isNull() else (skin, image)

    def handle_at(self, p: QPointF) -> tuple[str, SkinBox] | None:
        """The selected skin's handle at ``p`` ("scale", "turn" or "move") and its box."""
        found = self.selected_skin()
        if found is None:
            return None
        skin, image = found
        box = skin_box(self.positions(), skin, (image.width(), image.height()), self.view.scale)
        if box is None:
            return None
        spots = [("scale", c) for c in box.corners] + [("turn", box.knob), ("move", box.centre)]
        for kind, at in spots:
            q = self.to_screen(*at)
            if math.hypot(q.x() - p.x(), q.y() - p.y()) <= HANDLE_PX:
                return kind, box
        return None

    # -- drawing -------------------------------------------------------------------------------

    def paintEvent(self, event) -> None:
        paint(self, self)

    def forget_images(self) -> None:
        self._images.clear()
        self.scaled_images.clear()

    def image(self, path: str) -> QImage:
        """A skin's image, loaded once (see ``canvas_paint.load_image``); null if unreadable."""
        if path not in self._images:
            self._images[path] = load_image(path)
        return self._images[path]

    # -- input ---------------------------------------------------------------------------------

    def mousePressEvent(self, e: QMouseEvent) -> None:
        if self._editor is not None:
            self.finish_rename(keep=True)
        self.setFocus()
        button = e.button()
        if button == Qt.MouseButton.MiddleButton or (
            button == Qt.MouseButton.LeftButton and self._space
        ):
            self._pan = e.position()
            self._space_panned = self._space_panned or self._space
            self.setCursor(Qt.CursorShape.ClosedHandCursor)
            return
        self._press_at(e.position(), button)

    def mouseMoveEvent(self, e: QMouseEvent) -> None:
        p = e.position()
        if self._pan is not None:
            self.view.pan(p.x() - self._pan.x(), p.y() - self._pan.y())
            self._pan = p
            self.update()
        elif e.buttons() & Qt.MouseButton.LeftButton:
            self._move_to(p, 1.0)
        else:
            self._hover_at(p)

    def mouseReleaseEvent(self, e: QMouseEvent) -> None:
        if self._pan is not None:
            self._pan = None
            if self._space:
                self.setCursor(Qt.CursorShape.OpenHandCursor)
            else:
                self.unsetCursor()
        elif e.button() == Qt.MouseButton.LeftButton:
            self._release_at(e.position())

    def mouseDoubleClickEvent(self, e: QMouseEvent) -> None:
        self.mousePressEvent(e)  # as a second press, as before
        joint = self.joint_at(e.position())
        left = e.button() == Qt.MouseButton.LeftButton and not self._space
        if left and joint is not None and self.session.mode != "perform":
            self.start_rename(joint)

    def leaveEvent(self, event) -> None:
        self._pointer, self.hover = None, None
        self.update()
        super().leaveEvent(event)

    def tabletEvent(self, e: QTabletEvent) -> None:
        t = e.type()
        if t == QTabletEvent.Type.TabletPress:
            if self._editor is not None:
                self.finish_rename(keep=True)
            self.setFocus()
            self._press_at(e.position(), Qt.MouseButton.LeftButton)
        elif t == QTabletEvent.Type.TabletMove and e.pressure() > 0:
            self._move_to(e.position(), e.pressure(), (e.xTilt(), e.yTilt()))
        elif t == QTabletEvent.Type.TabletMove:
            self._hover_at(e.position())
        elif t == QTabletEvent.Type.TabletRelease:
            tapped = self._press[0] if self._press is not None and not self._dragging else None
            self._release_at(e.position())
            self._pen_tap(tapped)
        e.accept()  # no synthesized mouse events after it

    def _pen_tap(self, joint: str | None) -> None:
        """A pen has no double-click: two taps on a joint within the double-click time name
        it, as a double-click does."""
        now = time.monotonic()
        last, self._last_tap = self._last_tap, (joint, now) if joint is not None else None
        quick = last is not None and now - last[1] <= QApplication.doubleClickInterval() / 1000
        if joint is not None and quick and last is not None and last[0] == joint:
            self._last_tap = None
            if self.session.mode != "perform":
                self.start_rename(joint)

    def _hover_at(self, p: QPointF) -> None:
        joint = self.joint_at(p)
        band = self.session.mode == "draw" and self.selected is not None
        if joint != self.hover or band:
            self.update()
        self._pointer, self.hover = p, joint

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
        handle = self.handle_at(p) if s.mode != "perform" else None
        found = self.selected_skin()
        if handle is not None and found is not None and self.selected is not None:
            s.begin_drag()  # one edit however long the drag
            self._skin_drag = (handle[0], self.selected, found[0], handle[1], self.to_rig(p))
            return
        self._press = (joint, p)
        self._dragging = False
        if s.mode == "draw":
            self._press_to_draw(joint, p)
        elif joint is not None:
            self.selected = joint  # the joint the skin controls work on, too
            self.selection.emit(joint)
            if s.mode == "pose":
                s.begin_drag()  # one edit however long the drag (performing edits nothing)
        else:
            self.selected = None
            self.update()

    def _press_to_draw(self, joint: str | None, p: QPointF) -> None:
        s = self.session
        if self.root_tool and joint is not None:
            s.set_root(joint)
            self.root_tool = False
            self.message.emit(f"{joint} is the root")
            self.changed.emit()
            self._press = None
        elif joint is None:
            names = {j.name for j in s.state.drawing.joints}
            chained = self.selected is not None and self.selected in names
            new = s.add_joint(*self.to_rig(p), link_from=self.selected if chained else None)
            first = len(s.state.drawing.joints) == 1
            self.selected = new if chained or first else None  # a lone joint ends no chain
            self.hover = new
            if self.selected is not None:
                self.selection.emit(new)
            self._press = None
            self.changed.emit()
        else:
            self.selected = joint
            self.selection.emit(joint)
            self.update()

    def _move_to(self, p: QPointF, pressure: float, tilt=(0.0, 0.0)) -> None:
        s = self.session
        if self._skin_drag is not None:
            kind, bone_end, skin, box, start = self._skin_drag
            try:
                s.set_skin(bone_end, **DRAGS[kind](skin, box, start, self.to_rig(p)))
            except (KeyError, ValueError) as e:  # out of the file's range: said, not raised
                self.message.emit(str(e))
            self.update()
            return
        if self._press is None:
            return
        joint, start_at = self._press
        if not self._dragging and math.hypot(p.x() - start_at.x(), p.y() - start_at.y()) < 3:
            return
        self._dragging = True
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
        s = self.session
        if self._skin_drag is not None:
            self._skin_drag = None
            s.end_drag()
            self.changed.emit()
            self.update()
            return
        if self._press is None:
            return
        joint, _ = self._press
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

    # -- keys ----------------------------------------------------------------------------------

    def event(self, e: QEvent) -> bool:
        if e.type() == QEvent.Type.ShortcutOverride and isinstance(e, QKeyEvent):
            if e.key() == Qt.Key.Key_Space and self._editor is None:
                e.accept()  # held, it pans; tapped, it plays (on release: see keyReleaseEvent)
                return True
            if e.key() == Qt.Key.Key_Escape:
                self.escape()  # and the window's Esc (STOP) still goes on: not accepted
        return super().event(e)

    def escape(self) -> None:
        """Esc over the canvas: a name being edited is left as it was; else the root tool is
        put down, or the selection dropped (the next click places a joint on its own)."""
        if self._editor is not None:
            self.finish_rename(keep=False)
        elif self.root_tool:
            self.root_tool = False
        else:
            self.selected = None
        self.update()

    def keyPressEvent(self, e) -> None:
        s = self.session
        if e.key() == Qt.Key.Key_Space:
            if not e.isAutoRepeat():
                self._space, self._space_panned = True, False
                self.setCursor(Qt.CursorShape.OpenHandCursor)
            return
        if e.key() == Qt.Key.Key_Escape:
            self.escape()
            return
        delete = e.key() in (Qt.Key.Key_Delete, Qt.Key.Key_Backspace)
        if delete and s.mode == "draw" and self.selected is not None:
            s.remove_joint(self.selected)
            self.selected = None
            self.changed.emit()
            self.update()
            return
        super().keyPressEvent(e)

    def keyReleaseEvent(self, e) -> None:
        if e.key() == Qt.Key.Key_Space and not e.isAutoRepeat():
            panned = self._space_panned
            self._space = self._space_panned = False
            if self._pan is None:
                self.unsetCursor()
            if not panned:
                self.play_pause.emit()
            return
        super().keyReleaseEvent(e)

    # -- names ---------------------------------------------------------------------------------

    def start_rename(self, joint: str) -> None:
        """An editor for the joint's name, beside it (see ``name_editor``)."""
        if self._editor is not None:
            self.finish_rename(keep=True)
        pos = self.positions().get(joint)
        at = self.to_screen(*pos) if pos is not None else QPointF(20, 20)
        self._editor = NameEditor(self, joint, at, lambda keep: self.finish_rename(keep))
        self.renaming = joint
        self.update()

    def finish_rename(self, keep: bool) -> bool:
        """Ends the name editor; with ``keep``, renames the joint (one undoable edit).
        Whether the joint was renamed."""
        editor, old = self._editor, self.renaming
        if editor is None or old is None:
            return False
        self._editor, self.renaming = None, None
        new = editor.close_editor()
        self.setFocus()
        done = False
        if keep and new != old:
            try:
                self.session.rename_joint(old, new)
            except ValueError as e:
                self.message.emit(f"{old} keeps its name: {e}")
            else:
                done = True
                self.selected = new if self.selected == old else self.selected
                self.hover = new if self.hover == old else self.hover
                self.message.emit(f"{old} is now {new}")
                self.changed.emit()
        self.update()
        return done
