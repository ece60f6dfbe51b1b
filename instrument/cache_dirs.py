"""Where the emulator keeps data it can rebuild (packings, calibration tables, lever runs).

``$GRANULAR_RAFT_CACHE/<name>`` when set, else ``$XDG_CACHE_HOME/granular-raft/<name>``, else
``~/.cache/granular-raft/<name>``. Everything there can be deleted safely: it is remade (at a
cost) when needed.
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir(name: str) -> Path:
    """The cache folder ``name`` (not created)."""
    base = os.environ.get("GRANULAR_RAFT_CACHE")
    if base:
        return Path(base) / name
    xdg = os.environ.get("XDG_CACHE_HOME")
    root = Path(xdg) if xdg else Path.home() / ".cache"
    return root / "granular-raft" / name
