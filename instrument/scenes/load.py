"""Finding scenes: the built-in ones by name (scenes/builtin/NAME.yaml) and files by path.

:func:`load_scene` reads any file a program names (a Python user loading a scene reads their
own files). Over the wire a server confines ``SCENE:LOAD`` with a :class:`SceneLibrary`: the
built-in scenes, the files named at start, and the files inside the folders given at start
(``rheo serve --scene-dir``); anything else is refused with one message that reveals neither
the file's contents nor whether it exists. Every read is capped (regular files only, at most
``MAX_SCENE_BYTES``), and the YAML may hold at most ``MAX_YAML_ALIASES`` aliases (a file of
nested aliases, a "billion laughs", would otherwise grow without bound once expanded).
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterable
from importlib import resources
from pathlib import Path

from granular_raft.instrument.scenes.schema import Scene, parse_scene

MAX_SCENE_BYTES = 256 * 1024
"""Largest scene file read (a built-in scene is ~3 KB)."""


class SceneRefused(FileNotFoundError):
    """A name that is neither a built-in scene nor a file this library may read."""


def _builtin_folder():  # noqa: ANN202 - an importlib Traversable
    return resources.files("granular_raft.instrument.scenes").joinpath("builtin")


def builtin_scene_names() -> list[str]:
    """Names of the scenes shipped in instrument/scenes/builtin/."""
    folder = _builtin_folder()
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def _read_capped(path: Path) -> str:
    """The text of a regular file of at most MAX_SCENE_BYTES (OSError otherwise)."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise OSError(f"{path} is not a regular file")
        if info.st_size > MAX_SCENE_BYTES:
            raise OSError(f"{path} is larger than {MAX_SCENE_BYTES} bytes")
        data = os.read(fd, MAX_SCENE_BYTES + 1)
    finally:
        os.close(fd)
    if len(data) > MAX_SCENE_BYTES:
        raise OSError(f"{path} is larger than {MAX_SCENE_BYTES} bytes")
    return data.decode("utf-8")


def _builtin(text_name: str) -> tuple[str, str] | None:
    if text_name in builtin_scene_names():
        ref = _builtin_folder().joinpath(f"{text_name}.yaml")
        return f"<built-in scene {text_name}>", ref.read_text(encoding="utf-8")
    return None


def resolve_scene_text(name_or_path: str | Path) -> tuple[str, str]:
    """Return (source label, YAML text) for a built-in name or any readable file path."""
    text_name = str(name_or_path).strip()
    found = _builtin(text_name)
    if found is not None:
        return found
    path = Path(text_name)
    try:
        return str(path), _read_capped(path)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise FileNotFoundError(
            f"scene {text_name!r}: no such built-in scene and no readable scene file "
            f"({exc}); built-in scenes: {', '.join(builtin_scene_names())}") from None


class SceneLibrary:
    """The scenes a server may load: built-ins, named files and files under named folders."""

    def __init__(self, folders: Iterable[str | Path] = (), files: Iterable[str | Path] = ()
                 ) -> None:
        self.folders = tuple(Path(os.path.realpath(f)) for f in folders)
        self.files = frozenset(Path(os.path.realpath(f)) for f in files)

    def describe(self) -> str:
        """What may be loaded, for the refusal message (folder names are the operator's)."""
        parts = [f"built-in scenes: {', '.join(builtin_scene_names())}"]
        if self.folders:
            parts.append(f"scene files in {len(self.folders)} folder(s) given at start "
                         "(rheo serve --scene-dir)")
        else:
            parts.append("no scene folder was given at start (rheo serve --scene-dir DIR)")
        return "; ".join(parts)

    def _allowed(self, path: Path) -> bool:
        if path in self.files:
            return True
        return any(path.is_relative_to(folder) for folder in self.folders)

    def resolve(self, name_or_path: str | Path) -> tuple[str, str]:
        """(source label, text) of a scene this library may load, else SceneRefused."""
        text_name = str(name_or_path).strip()
        found = _builtin(text_name)
        if found is not None:
            return found
        refusal = SceneRefused(f"no built-in scene and no scene file this server may read is "
                               f"called {text_name[:200]!r}; allowed: {self.describe()}")
        try:
            path = Path(os.path.realpath(text_name))
            if not self._allowed(path):
                raise refusal
            return str(path), _read_capped(path)
        except (OSError, UnicodeDecodeError, ValueError):
            raise refusal from None

    def load(self, name_or_path: str | Path) -> Scene:
        source, text = self.resolve(name_or_path)
        return parse_scene(text, source)


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a built-in scene by name or a scene file by path, validated."""
    source, text = resolve_scene_text(name_or_path)
    return parse_scene(text, source)
