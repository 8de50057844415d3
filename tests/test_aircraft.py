"""sna/aircraft.py: the airframe's empty mass read from its JSBSim model."""

from __future__ import annotations

from pathlib import Path

import pytest

from sna.aircraft import empty_mass_kg, load_aircraft
from sna.errors import AircraftFileError


def model(tmp_path: Path, balance: str) -> Path:
    path = tmp_path / "m.xml"
    path.write_text(f"<fdm_config><mass_balance>{balance}</mass_balance></fdm_config>")
    return path


def test_the_p200_weighs_what_its_model_says() -> None:
    assert empty_mass_kg(load_aircraft("p200").model_path) == 4.0  # emptywt, payload left out


@pytest.mark.parametrize(
    ("balance", "kg"),
    [
        ('<emptywt unit="KG">3.5</emptywt>', 3.5),
        ("<emptywt>10.0</emptywt>", 4.5359237),  # JSBSim's default unit is LBS
        (
            '<emptywt unit="KG">3</emptywt>'
            '<pointmass name="payload"><weight unit="KG">1.0</weight></pointmass>'
            '<pointmass name="battery"><weight unit="LBS">2.0</weight></pointmass>',
            3.0 + 2.0 * 0.45359237,  # pointmass 0 is the payload, the others are airframe
        ),
    ],
)
def test_empty_mass_units_and_point_masses(tmp_path: Path, balance: str, kg: float) -> None:
    assert empty_mass_kg(model(tmp_path, balance)) == pytest.approx(kg, rel=1e-12)


@pytest.mark.parametrize(
    ("balance", "where"),
    [
        ("", "mass_balance.emptywt: missing"),
        ('<emptywt unit="SLUG">1</emptywt>', "mass_balance.emptywt: not a mass"),
        ('<emptywt unit="KG">heavy</emptywt>', "mass_balance.emptywt: not a mass"),
        (
            '<emptywt unit="KG">3</emptywt><pointmass/><pointmass><weight>-1</weight></pointmass>',
            r"mass_balance.pointmass\[1\].weight: not a mass",
        ),
    ],
)
def test_a_bad_mass_names_the_file_and_the_field(tmp_path: Path, balance: str, where: str) -> None:
    path = model(tmp_path, balance)
    with pytest.raises(AircraftFileError, match=f"m.xml: {where}"):
        empty_mass_kg(path)
    with pytest.raises(AircraftFileError, match="cannot read"):
        empty_mass_kg(tmp_path / "absent.xml")
