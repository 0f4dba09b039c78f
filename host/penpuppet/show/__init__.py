"""Shows: one document holding a rig, its key sets, takes, layers and puppet settings."""

from penpuppet.show.model import Show

__all__ = ["Show"]
