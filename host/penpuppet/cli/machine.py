"""What ``penpuppet doctor`` reads of the machine, in one place: files under a root folder, the
environment, the user and the groups of this login, and where a Python module would be found.

``Machine.here()`` is this machine; a test builds one over a folder laid out as a machine (its
``dev/``, ``sys/``, ``etc/``...), with a user and groups of its own. Nothing here writes,
opens a device or imports a module: opening a serial port would reset an Arduino, so whether a
node opens is read from its permissions (``os.access`` on this machine, which honours the
ACLs udev's ``uaccess`` gives; the mode bits for another root).
"""

from __future__ import annotations

import grp
import importlib.util
import os
import pwd
import stat
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[3]  # the checkout this penpuppet runs from
RULES = REPOSITORY / "hardware" / "99-penpuppet.rules"


def find_module(name: str) -> Path | None:
    """Where ``name`` would be imported from (its file), without importing it."""
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    return Path(spec.origin) if spec is not None and spec.origin else None


@dataclass(frozen=True)
class Machine:
    root: Path = Path("/")
    env: Mapping[str, str] = field(default_factory=dict)
    user: str = "root"
    uid: int = 0
    gids: frozenset[int] = frozenset()  # the groups of this login (new ones need a new login)
    modules: Callable[[str], Path | None] = find_module
    rules: Path = RULES  # our udev rules, to compare the installed copy with
    python: str = sys.executable  # for the pip commands a fix gives
    live: bool = False  # this very machine, for this process: os.access answers

    @classmethod
    def here(cls) -> Machine:
        uid = os.getuid()
        try:
            user = pwd.getpwuid(uid).pw_name
        except KeyError:
            user = os.environ.get("USER", str(uid))
        gids = frozenset({os.getgid(), *os.getgroups()})
        return cls(Path("/"), dict(os.environ), user, uid, gids, live=True)

    def path(self, name: str) -> Path:
        """``name`` (an absolute path on the machine) under the root."""
        return self.root / name.lstrip("/")

    def glob(self, pattern: str) -> list[str]:
        """The machine's paths matching an absolute ``pattern``, as the machine names them,
        in natural order (ttyUSB2 before ttyUSB10)."""
        found = ["/" + str(p.relative_to(self.root)) for p in self.root.glob(pattern.lstrip("/"))]
        return sorted(found, key=lambda n: (len(n), n))

    def exists(self, name: str) -> bool:
        return self.path(name).exists()

    def read(self, name: str) -> str | None:
        try:
            return self.path(name).read_text(errors="replace")
        except OSError:
            return None

    def which(self, command: str) -> str | None:
        """The executable ``command`` on the machine's PATH, as the machine names it."""
        for folder in self.env.get("PATH", "/usr/bin:/bin").split(os.pathsep):
            if not folder.startswith("/"):
                continue
            p = self.path(os.path.join(folder, command))
            if p.is_file() and os.access(p, os.X_OK):
                return os.path.join(folder, command)
        return None

    def opens(self, name: str) -> bool:
        """Whether this user may open ``name`` for reading and writing."""
        p = self.path(name)
        if self.live:
            return os.access(p, os.R_OK | os.W_OK)
        if self.uid == 0:
            return True
        try:
            st = p.stat()
        except OSError:
            return False
        if st.st_uid == self.uid:
            want = stat.S_IRUSR | stat.S_IWUSR
        elif st.st_gid in self.gids:
            want = stat.S_IRGRP | stat.S_IWGRP
        else:
            want = stat.S_IROTH | stat.S_IWOTH
        return st.st_mode & want == want

    def owner_group(self, name: str) -> str | None:
        """The name of the group owning ``name`` (its number where the machine has no name)."""
        try:
            gid = self.path(name).stat().st_gid
        except OSError:
            return None
        for group, (number, _) in self.groups().items():
            if number == gid:
                return group
        return str(gid)

    def groups(self) -> dict[str, tuple[int, tuple[str, ...]]]:
        """The machine's groups: name -> (number, the members it lists); ``/etc/group``, and on
        this machine what the system's group database adds (LDAP, say)."""
        found: dict[str, tuple[int, tuple[str, ...]]] = {}
        for line in (self.read("/etc/group") or "").splitlines():
            parts = line.split(":")
            if len(parts) == 4 and parts[2].isdigit():
                found[parts[0]] = (int(parts[2]), tuple(m for m in parts[3].split(",") if m))
        if self.live:
            for g in grp.getgrall():
                found.setdefault(g.gr_name, (g.gr_gid, tuple(g.gr_mem)))
        return found

    def membership(self, group: str) -> str:
        """``now`` (this login has the group), ``next login`` (the account is in it, this
        login started before) or ``no``."""
        number, members = self.groups().get(group, (None, ()))
        if number is None:
            return "no"
        if self.uid == 0 or number in self.gids:
            return "now"
        return "next login" if self.user in members else "no"
