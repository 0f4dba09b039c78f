"""The desktop app (PySide6): draw, pose, bind, perform and layer with a pen, and mirror it onto
the puppet. ``session`` is the document and its edits as plain data; the rest is Qt."""
