"""Packings kept on disk: a second load of the same DEM scene skips the packing.

Packing a sector (walls, then disks compressed to the surface fraction) is the slow part of
building a DEM raft. A packing depends only on the sector's configuration, the seed and the
code that makes it, so it is stored under a key hashing all three, in
``$GRANULAR_RAFT_CACHE/packings`` (default ``~/.cache/granular-raft/packings``, or under
``$XDG_CACHE_HOME``). Files are written atomically; an unreadable or foreign file is ignored
and rebuilt. The cache holds data only: deleting it is always safe.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from granular_raft.instrument.cache_dirs import cache_dir as cache_root
from granular_raft.instrument.rafts.dem.config import DemConfig
from granular_raft.instrument.rafts.dem.walls import WallSet

FORMAT = 1
_CODE = ("packing.py", "walls.py", "sizes.py", "geometry.py", "kernels.py", "contact.py",
         "lubrication.py",
         "neighbours.py", "layout.py", "config.py")
"""The modules whose code decides the packing: a change to any makes a new key."""


def cache_dir() -> Path:
    """Where packings are kept."""
    return cache_root("packings")


def _code_digest() -> str:
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in _CODE:
        digest.update(name.encode())
        digest.update((here / name).read_bytes())
    return digest.hexdigest()


def packing_key(cfg: DemConfig, seed: int) -> str:
    """Hash of what the packing depends on (the label of the scene file excluded)."""
    fields = {k: v for k, v in dataclasses.asdict(cfg).items() if k != "source"}
    text = json.dumps({"format": FORMAT, "config": fields, "seed": int(seed),
                       "code": _code_digest()}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def load(key: str) -> tuple[np.ndarray, np.ndarray, WallSet] | None:
    """(xy, radii, walls) of a stored packing, or None."""
    path = cache_dir() / f"{key}.npz"
    try:
        with np.load(path) as data:
            if int(data["format"]) != FORMAT:
                return None
            walls = WallSet(data["wall_x"], data["wall_y"], data["wall_radius"],
                            data["wall_moving"].astype(bool),
                            float(data["wall_surface_row_area_m2"]))
            return data["xy"].copy(), data["radii"].copy(), walls
    except (OSError, KeyError, ValueError):
        return None


def store(key: str, xy: np.ndarray, radii: np.ndarray, walls: WallSet) -> None:
    """Keep a packing (silently skipped when the cache cannot be written)."""
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f"{key}.{os.getpid()}.tmp.npz"
        np.savez(tmp, format=FORMAT, xy=xy, radii=radii, wall_x=walls.x, wall_y=walls.y,
                 wall_radius=walls.radius, wall_moving=walls.moving,
                 wall_surface_row_area_m2=walls.surface_row_area_m2)
        tmp.replace(folder / f"{key}.npz")
    except OSError:
        pass
