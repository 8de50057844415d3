"""Aircraft as folders: ``<root>/<name>/manifest.toml`` says what the adapter needs.

A second airframe is a folder, not code: its JSBSim model, its autopilot gains file, the JSBSim
property names of its propulsion and battery, and the limits of its loading. The registry of
aircraft is the set of folders under a root that hold a manifest (:func:`aircraft_names`); the
default root is this repository's ``aircraft/``.
"""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from pydantic import Field, ValidationError

from sna.config import ConfigModel
from sna.errors import AircraftFileError

__all__ = [
    "MANIFEST",
    "Aircraft",
    "PropulsionProperties",
    "aircraft_names",
    "default_aircraft_root",
    "empty_mass_kg",
    "load_aircraft",
]

MANIFEST = "manifest.toml"

_KG_PER = {"KG": 1.0, "LBS": 0.45359237}
"""JSBSim's mass units (``LBS`` when none is given)."""


def default_aircraft_root() -> Path:
    """The repository's ``aircraft/`` folder."""
    return Path(__file__).resolve().parents[1] / "aircraft"


class PropulsionProperties(ConfigModel):
    """JSBSim property names the adapter reads (thrust, battery power) and writes (the motor
    switch, cleared when the battery is empty)."""

    thrust_n: str = Field(min_length=1, max_length=200)
    battery_power_w: str = Field(min_length=1, max_length=200)
    motor_enabled: str = Field(min_length=1, max_length=200)
    voltage_ratio: str | None = Field(
        None,
        min_length=1,
        max_length=200,
        description="written: the pack's terminal / nominal voltage (absent: nominal voltage)",
    )


class AircraftLimits(ConfigModel):
    payload_max_kg: float = Field(ge=0.0, le=1000.0, description="largest payload point mass")


class _Manifest(ConfigModel):
    manifest_version: int = Field(ge=1, le=1)
    name: str = Field(min_length=1, max_length=100)
    display_name: str = Field("", max_length=100, description="how messages name it")
    description: str = Field("", max_length=500)
    jsbsim_model: str = Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_-]+$")
    gains_file: str = Field(min_length=1, max_length=200)
    properties: PropulsionProperties
    limits: AircraftLimits


@dataclass(frozen=True, slots=True)
class Aircraft:
    """One airframe: where it lives and what its manifest says."""

    name: str
    folder: Path
    jsbsim_model: str
    gains_path: Path
    properties: PropulsionProperties
    payload_max_kg: float
    description: str = ""
    display_name: str = ""
    """How messages name it (the folder name when the manifest gives none)."""

    @property
    def root(self) -> Path:
        """The folder holding this aircraft's folder (JSBSim's ``aircraft/`` directory)."""
        return self.folder.parent

    @property
    def model_path(self) -> Path:
        """The JSBSim model file, ``<folder>/<jsbsim_model>.xml``."""
        return self.folder / f"{self.jsbsim_model}.xml"


def empty_mass_kg(model_path: Path) -> float:
    """The airframe's mass without payload, kg: the JSBSim model's ``<emptywt>`` plus every
    ``<pointmass>`` but the first (pointmass 0 is the payload, which the adapter sets from
    ``aircraft.payload_kg``). What JSBSim flies, so the kinematic twin flies the same mass.
    An :class:`AircraftFileError` naming the file when it cannot be read or lacks the mass."""
    try:
        balance = ET.parse(model_path).getroot().find("mass_balance")
    except (OSError, ET.ParseError) as error:
        raise AircraftFileError(f"{model_path}: cannot read: {error}") from None
    empty = None if balance is None else balance.find("emptywt")
    if balance is None or empty is None:
        raise AircraftFileError(f"{model_path}: mass_balance.emptywt: missing")
    weights = [("mass_balance.emptywt", empty)] + [
        (f"mass_balance.pointmass[{k}].weight", p.find("weight"))
        for k, p in enumerate(balance.findall("pointmass"))
        if k > 0
    ]
    total = 0.0
    for where, element in weights:
        unit = "LBS" if element is None else element.get("unit", "LBS").upper()
        try:
            value = float(element.text or "") if element is not None else float("nan")
        except ValueError:
            value = float("nan")
        if unit not in _KG_PER or not value >= 0.0:
            raise AircraftFileError(f"{model_path}: {where}: not a mass in KG or LBS")
        total += value * _KG_PER[unit]
    return total


def aircraft_names(root: Path | None = None) -> tuple[str, ...]:
    """The aircraft under ``root`` (folders with a manifest), sorted."""
    root = default_aircraft_root() if root is None else root
    if not root.is_dir():
        return ()
    return tuple(sorted(p.parent.name for p in root.glob(f"*/{MANIFEST}")))


def load_aircraft(name: str, root: Path | None = None) -> Aircraft:
    """The aircraft ``name`` under ``root``; an :class:`AircraftFileError` naming the file and
    the field when the folder or its manifest is missing or wrong."""
    root = default_aircraft_root() if root is None else root
    path = root / name / MANIFEST
    if not path.is_file():
        known = ", ".join(aircraft_names(root)) or "none"
        raise AircraftFileError(f"{path}: no such aircraft manifest (aircraft in {root}: {known})")
    try:
        manifest = _Manifest.model_validate(tomllib.loads(path.read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise AircraftFileError(f"{path}: cannot read: {error}") from None
    except ValidationError as error:
        item = error.errors()[0]
        where = ".".join(str(p) for p in item["loc"]) or "(top level)"
        raise AircraftFileError(f"{path}: {where}: {item['msg']}") from None
    return Aircraft(
        name=name,
        folder=path.parent,
        jsbsim_model=manifest.jsbsim_model,
        gains_path=path.parent / manifest.gains_file,
        properties=manifest.properties,
        payload_max_kg=manifest.limits.payload_max_kg,
        description=manifest.description,
        display_name=manifest.display_name or name,
    )
