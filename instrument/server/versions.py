"""Software versions for ``SYST:VERS?``, read from package metadata (no heavy imports)."""

from __future__ import annotations

import platform
import tomllib
from importlib import metadata
from pathlib import Path

PROJECT_DISTRIBUTION = "granular-raft-rheometer"


def _distribution_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "unknown"


def project_version() -> str:
    """Installed version of the project, else the one in a source tree's pyproject.toml."""
    version = _distribution_version(PROJECT_DISTRIBUTION)
    if version != "unknown":
        return version
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        return str(tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]["version"])
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return "unknown"


def versions() -> dict[str, str]:
    """``{"project": ..., "numpy": ..., "numba": ..., "pyzmq": ..., "python": ...}``."""
    return {
        "project": project_version(),
        "numpy": _distribution_version("numpy"),
        "numba": _distribution_version("numba"),
        "pyzmq": _distribution_version("pyzmq"),
        "python": platform.python_version(),
    }
