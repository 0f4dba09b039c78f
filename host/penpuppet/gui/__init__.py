"""The desktop app (PySide6): draw, pose, bind, perform and layer with a pen, and mirror it onto
the puppet. ``session`` (the edits) over ``performer`` (performing and recording), ``history``
(undo, drags, the playhead), ``recording``, ``document`` and ``drawing`` is the document as plain
data, with no Qt; the rest is Qt widgets that display it and dispatch to it."""
