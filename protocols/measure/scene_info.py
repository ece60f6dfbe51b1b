"""What a procedure may read from the instrument's scene text (``SCENE:YAML?``), as plain YAML.

Used to scale torques to a sample's static yield torque (``relative_to: yield``) and, by the
report, to say what the scene put in (its raft model and values, the blank's side-wall torque);
the emulator is never imported. Keys a scene leaves out take the emulator's documented defaults
(docs/scenes.md): R = 30 mm, e = 4.5 mm, chi = 0.034 N/m, contact angle 80 deg. A real
instrument has no scene text: such sweeps then need torques in N·m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import yaml

DEFAULT_RADIUS_M = 0.030
DEFAULT_GAP_M = 0.0045
DEFAULT_CHI_N_M = 0.034
DEFAULT_CONTACT_ANGLE_DEG = 80.0
DEFAULT_OUTER_GAP_M = 0.0045
DEFAULT_IMMERSION_M = 0.010
DEFAULT_VISCOSITY_PA_S = 1.8e-3


class SceneInfoError(ValueError):
    """The scene text does not give what was asked for."""


@dataclass(frozen=True)
class SceneInfo:
    """Geometry and raft values of a scene (SI)."""

    name: str
    radius_m: float
    inner_gap_m: float
    yield_stress_n_m: float | None
    phi: float | None
    outer_gap_m: float = DEFAULT_OUTER_GAP_M
    immersion_depth_m: float = DEFAULT_IMMERSION_M
    wall_thickness_m: float = 0.0
    viscosity_pa_s: float = DEFAULT_VISCOSITY_PA_S
    raft_model: str | None = None
    """The scene's ``raft.model`` (``bingham``, ``dem``, ...); ``None``: no raft (a blank)."""
    raft: dict[str, Any] | None = None
    """The scene's ``raft:`` section as written (``None``: no raft)."""
    yield_torque_n_m: float | None = None
    """The static yield torque as the instrument states it (``SCENE:RAFT?``), when the scene
    text has no yield stress (a raft whose law is fitted at load); it takes precedence."""

    @property
    def static_yield_torque_n_m(self) -> float:
        """The smallest torque that makes the raft flow: the instrument's own figure where it
        gives one, else 2 pi tau_0 ((R - e)^2 + R^2) from the scene text."""
        if self.yield_torque_n_m is not None:
            return self.yield_torque_n_m
        if self.yield_stress_n_m is None:
            raise SceneInfoError(f"scene {self.name!r} has no raft with a yield stress")
        r, e = self.radius_m, self.inner_gap_m
        return 2 * math.pi * self.yield_stress_n_m * ((r - e) ** 2 + r**2)


def _section(document: dict[str, Any], key: str) -> dict[str, Any]:
    value = document.get(key) or {}
    return value if isinstance(value, dict) else {}


def parse_scene_info(text: str) -> SceneInfo:
    """Read a scene's YAML text; tau_0 from ``yield_stress_n_m`` or ``..._over_sigma``."""
    if not text.strip():
        raise SceneInfoError("the instrument gave no scene text (SCENE:YAML?)")
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SceneInfoError(f"scene text is not YAML: {exc}") from None
    if not isinstance(document, dict):
        raise SceneInfoError("scene text is not a mapping")
    geometry = _section(document, "geometry")
    liquid = _section(document, "liquid")
    raft = _section(document, "raft")
    tau0: float | None = None
    if raft.get("yield_stress_n_m") is not None:
        tau0 = float(raft["yield_stress_n_m"])
    elif raft.get("yield_stress_over_sigma") is not None:
        chi = float(liquid.get("surface_tension_n_m", DEFAULT_CHI_N_M))
        angle = float(raft.get("contact_angle_deg", DEFAULT_CONTACT_ANGLE_DEG))
        tau0 = float(raft["yield_stress_over_sigma"]) * chi * math.cos(math.radians(angle))
    phi = raft.get("phi")
    model = str(raft.get("model", "none")) if raft else "none"  # as the emulator reads it
    return SceneInfo(
        name=str(document.get("name", "")),
        radius_m=float(geometry.get("cylinder_radius_m", DEFAULT_RADIUS_M)),
        inner_gap_m=float(geometry.get("inner_gap_m", DEFAULT_GAP_M)),
        yield_stress_n_m=tau0,
        phi=None if phi is None else float(phi),
        outer_gap_m=float(geometry.get("outer_gap_m", DEFAULT_OUTER_GAP_M)),
        immersion_depth_m=float(geometry.get("immersion_depth_m", DEFAULT_IMMERSION_M)),
        wall_thickness_m=float(geometry.get("cylinder_wall_thickness_m", 0.0)),
        viscosity_pa_s=float(liquid.get("viscosity_pa_s", DEFAULT_VISCOSITY_PA_S)),
        raft_model=model if model != "none" else None,
        raft=dict(raft) if model != "none" else None,
    )
