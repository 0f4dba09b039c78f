"""Files given by a path or by a bundled name: a package's library (``library/NAME.json``
inside it, the bundled rigs and shows), where a command takes a name as well as a path."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from penpuppet.fileio.check import FormatError, Problem
from penpuppet.fileio.read import shown_path


class Library:
    """The bundled files of ``package`` (``what`` they are, for messages: ``rig``), and the
    other names they go by (``aliases``: name -> bundled name; ``aliases_are`` says what
    those names are in a message)."""

    def __init__(
        self,
        package: str,
        what: str,
        aliases: Mapping[str, str] | None = None,
        aliases_are: str = "",
    ) -> None:
        self.package, self.what = package, what
        self.aliases = dict(aliases or {})
        self.aliases_are = aliases_are

    def names(self) -> list[str]:
        """The bundled files' names."""
        folder = resources.files(self.package) / "library"
        return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))

    def path(self, spec: str | os.PathLike[str]) -> Path | None:
        """The file ``spec`` names when it is a path (a ``.json`` name, a file that exists, or
        a name with a folder in it); None when it can only be a bundled name."""
        path = Path(spec)
        if path.suffix == ".json" or _exists(path) or os.sep in str(spec):
            return path
        return None

    def folder(self) -> str | None:
        """The library's folder on disk, where files a bundled one names (a show's audio) are
        found; None where the package is not a folder (a zip)."""
        folder = resources.files(self.package) / "library"
        return str(folder) if isinstance(folder, Path) and folder.is_dir() else None

    def bundled(self, name: str) -> tuple[Any, str]:
        """A bundled file's JSON (by its name or an alias) and what messages call it; a
        FormatError listing the names there are when there is no such file."""
        name = self.aliases.get(name, name)
        names = self.names()
        if name in names:
            resource = resources.files(self.package) / "library" / f"{name}.json"
            return json.loads(resource.read_text("utf-8")), f"bundled {self.what} {name!r}"
        also = f"; {self.aliases_are}: {', '.join(self.aliases)}" if self.aliases else ""
        raise FormatError(
            [
                Problem(
                    "",
                    f"no such file, and no bundled {self.what} of that name "
                    f"({', '.join(names)}{also})",
                )
            ],
            shown_path(name),
        )


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):  # a name too long for the file system, say
        return False
