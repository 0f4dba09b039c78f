"""Shell completion through argcomplete: ``penpuppet completion bash|zsh`` prints the script a
shell sources; on each TAB that script runs ``penpuppet`` with ``_ARGCOMPLETE`` set, and
``complete`` answers from the parser, built with the options of the command being typed only
(the command table's lazy loading holds for a TAB as for ``--help``).

Beside argparse's own commands, options and choices, the completers here give the bundled
shows and characters, the output specs (with the serial ports and I2C buses there are) and the
pen sources, each with file paths where a file may go.
"""

from __future__ import annotations

# imports inside functions: argcomplete, and the libraries, load on a TAB only: --help stays fast
import argparse
import glob
import os
import sys
from collections.abc import Callable
from typing import Any

SHELLS = ("bash", "zsh")
SERIAL = ("/dev/serial/by-id/*", "/dev/ttyUSB*", "/dev/ttyACM*", "/dev/pts/[0-9]*")

Completer = Callable[..., list[str]]


def completes(action: argparse.Action, completer: Completer) -> None:
    """Give ``action`` a completer (argcomplete reads the ``completer`` attribute)."""
    setattr(action, "completer", completer)  # noqa: B010 (argparse.Action declares none)


def complete(build: Callable[[list[str]], argparse.ArgumentParser]) -> None:
    """Print the completions of the command line a shell gives (COMP_LINE) and exit; ``build``
    makes the parser for the words typed so far."""
    import argcomplete

    line = os.environ.get("COMP_LINE", "")[: int(os.environ.get("COMP_POINT", "0") or 0) or None]
    # options are offered once a word starts with -, so that a TAB after a command lists its
    # arguments (the shows, say) rather than every option first
    argcomplete.autocomplete(build(line.split()[1:]), always_complete_options=False)


def _files(prefix: str) -> list[str]:
    from argcomplete.completers import FilesCompleter

    return list(FilesCompleter()(prefix))


def _matching(prefix: str, words: list[str]) -> list[str]:
    return [w for w in words if w.startswith(prefix)]


def shows(prefix: str, **_: Any) -> list[str]:
    """A show: the bundled ones, the characters (for their shows), or a file."""
    from penpuppet.show.files import CHARACTER_SHOWS, library_names

    return _matching(prefix, [*library_names(), *CHARACTER_SHOWS]) + _files(prefix)


def rigs(prefix: str, **_: Any) -> list[str]:
    """A rig: the bundled characters, or a file."""
    from penpuppet.rig.files import library_names

    return _matching(prefix, library_names()) + _files(prefix)


def shows_and_rigs(prefix: str, **kwargs: Any) -> list[str]:
    return sorted(set(shows(prefix) + rigs(prefix)))


def outputs(prefix: str, **_: Any) -> list[str]:
    """An output spec: its kind, then for a serial one the ports there are, for a PCA9685 the
    I2C buses (and sim), for sACN and Art-Net an example universe and host."""
    from penpuppet.puppet.names import OUTPUTS

    kind, colon, _rest = prefix.partition(":")
    if not colon:
        return _matching(prefix, [name if name == "sim" else name + ":" for name in OUTPUTS])
    if kind == "sacn":  # a universe, multicast or to a host
        return _matching(prefix, ["sacn:1", "sacn:1@127.0.0.1"])
    if kind == "artnet":
        return _matching(prefix, ["artnet:127.0.0.1", "artnet:2.255.255.255:0"])
    if kind == "pca9685":
        buses = [p.rsplit("-", 1)[1] for p in glob.glob("/dev/i2c-*")]
        return _matching(prefix, [f"pca9685:{b}" for b in ["sim", *sorted(buses)]])
    if kind in OUTPUTS:
        ports = sorted({p for pattern in SERIAL for p in glob.glob(pattern)})
        return _matching(prefix, [f"{kind}:{p}" for p in ports])
    return []


def pens(prefix: str, **_: Any) -> list[str]:
    """A pen source: trace:FILE, hidrec:FILE, hid, or hid:PATH (the hidraw nodes there are)."""
    kind, colon, rest = prefix.partition(":")
    if not colon:
        return _matching(prefix, ["trace:", "hidrec:", "hid", "hid:"])
    if kind == "hid":
        return _matching(prefix, [f"hid:{p}" for p in sorted(glob.glob("/dev/hidraw*"))])
    if kind in ("trace", "hidrec"):
        return [f"{kind}:{p}" for p in _files(rest)]
    return []


def setup_completion(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Prints the completion script for a shell: commands, options, choices, the bundled "
        "shows and characters, outputs, pen sources and files complete on TAB. Enable it with "
        'eval "$(penpuppet completion bash)" in ~/.bashrc, or the same with zsh in ~/.zshrc '
        "(after compinit)."
    )
    p.epilog = 'example: eval "$(penpuppet completion bash)"'
    p.add_argument("shell", choices=SHELLS, help="the shell the script is for")
    p.set_defaults(func=cmd_completion)


def cmd_completion(args: argparse.Namespace) -> int:
    try:
        import argcomplete
    except ImportError:  # (said here: cli.args, where UsageError is, imports this module)
        print("penpuppet: completion needs argcomplete (pip install 'argcomplete>=3.1')",
              file=sys.stderr)  # fmt: skip
        return 1
    print(argcomplete.shellcode(["penpuppet"], shell=args.shell), end="")
    return 0
