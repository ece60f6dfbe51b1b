"""Loading a DEM scene file for ``rheo sim dem`` and ``rheo bench dem``.

Uses the project's scene loader (instrument.scene.load_scene) when it exists; until then it
reads the YAML itself and validates the raft section through dem_config_from_section. Only
this module knows where scenes come from, so that the swap is one function.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import yaml

from instrument.dem.config import DemConfig, dem_config_from_section
from instrument.validation import ConfigError

SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"


def _resolve(name_or_path: str) -> Path:
    """A file path as given, or a built-in scene by name (instrument/scenes/NAME.yaml)."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") and path.exists():
        return path
    built_in = SCENES_DIR / f"{name_or_path}.yaml"
    if built_in.exists():
        return built_in
    known = ", ".join(sorted(p.stem for p in SCENES_DIR.glob("raft-dem-*.yaml")))
    raise ConfigError(str(name_or_path), "<scene>", name_or_path,
                      f"no such scene file or built-in scene; built-in DEM scenes: {known}")


def _fallback(name_or_path: str) -> tuple[DemConfig, int, str]:
    """Read the YAML directly (used only when instrument.scene is not importable)."""
    path = _resolve(name_or_path)
    source = str(path)
    with open(path, encoding="utf-8") as fh:
        raw = yaml.safe_load(fh)
    if not isinstance(raw, Mapping):
        raise ConfigError(source, "<top level>", raw, "allowed: a mapping of keys")
    raft = raw.get("raft")
    if not isinstance(raft, Mapping) or raft.get("model") != "dem":
        raise ConfigError(source, "raft.model", None if not isinstance(raft, Mapping)
                          else raft.get("model"), "this command needs a raft with model: dem")
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(source, "seed", seed, "allowed: an integer >= 0")
    cfg = dem_config_from_section(raft, raw.get("geometry", {}), raw.get("liquid", {}), source)
    return cfg, seed, str(raw.get("name", path.stem))


def load_dem_scene(name_or_path: str) -> tuple[DemConfig, int, str]:
    """(DemConfig, seed, scene name) of a scene whose raft.model is "dem"."""
    try:
        from instrument.scene import load_scene
    except ImportError:
        return _fallback(name_or_path)
    scene = load_scene(name_or_path)
    if not isinstance(scene.raft, DemConfig):
        raise ConfigError(scene.source, "raft.model", scene.raft_model,
                          "this command needs a raft with model: dem")
    return scene.raft, scene.seed, scene.name
