"""The scripts that derive the P 200 model (aircraft/p200/derive_*.py): the checked-in JSBSim
files are their output, and their methods pass independent physical checks."""

from __future__ import annotations

import importlib.util
import math
import sys
from dataclasses import dataclass
from types import ModuleType

import numpy as np
import pytest

from sna.dynamics.jsbsim_fdm import FdmConfig, JSBSimFDM, default_aircraft_root

P200 = default_aircraft_root() / "p200"


def _load(name: str) -> ModuleType:
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, P200 / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def aero() -> ModuleType:
    return _load("derive_aero")


@pytest.fixture(scope="module")
def prop() -> ModuleType:
    return _load("derive_propulsion")


@pytest.fixture(scope="module")
def derived(aero: ModuleType):
    return aero.derive()


@pytest.fixture(scope="module")
def thrust_map(prop: ModuleType):
    return prop.thrust_map()


def test_checked_in_model_is_the_derivation_output(aero: ModuleType, derived) -> None:
    assert (P200 / "p200.xml").read_text() == aero.model_xml(derived)


def test_checked_in_propulsion_is_the_derivation_output(prop: ModuleType, thrust_map) -> None:
    assert prop.SYSTEM_PATH.read_text() == prop.system_xml(thrust_map, prop.THRUST_REF_N)
    assert prop.ENGINE_PATH.read_text() == prop.engine_xml()


@dataclass(frozen=True)
class _EllipticWing:
    """Just the geometry the lifting line reads, with an elliptic chord."""

    span_m: float = 2.0
    root_chord_m: float = 0.3
    airfoil_lift_slope: float = 2 * math.pi

    @property
    def area_m2(self) -> float:
        return math.pi / 4 * self.span_m * self.root_chord_m

    @property
    def aspect_ratio(self) -> float:
        return self.span_m**2 / self.area_m2

    def chord_m(self, y: np.ndarray) -> np.ndarray:
        return self.root_chord_m * np.sqrt(1 - (2 * np.asarray(y) / self.span_m) ** 2)


def test_lifting_line_reproduces_the_elliptic_wing(aero: ModuleType) -> None:
    """Oracle: Prandtl's closed form, CL_alpha = a0 / (1 + a0 / (pi A)), e = 1."""
    wing = _EllipticWing()
    sol = aero.LiftingLine(wing).solve(np.ones(40))
    a0, a_r = wing.airfoil_lift_slope, wing.aspect_ratio
    assert sol["CL"] == pytest.approx(a0 / (1 + a0 / (math.pi * a_r)), rel=1e-3)
    assert sol["CL"] ** 2 / (math.pi * a_r * sol["CDi"]) == pytest.approx(1.0, rel=1e-3)
    assert sol["Cl"] == pytest.approx(0.0, abs=1e-12)  # symmetric load, no roll
    # the lift integrated from the loading is the Fourier result
    lift = float(np.sum(sol["lift_per_q"] * sol["dy"])) / wing.area_m2
    assert lift == pytest.approx(sol["CL"], rel=2e-3)


def test_wing_lift_slope_agrees_with_helmbold(derived) -> None:
    v = derived.values
    assert v["CLa_wing"] == pytest.approx(v["CLa_wing_helmbold"], rel=0.03)
    assert 0.9 < v["e_span_ll"] <= 1.0


def test_stability_derivative_signs(derived) -> None:
    v = derived.values
    assert v["Cma_about_cg"] < 0 < v["Cnb"]  # statically stable in pitch and yaw
    assert v["Clb"] < 0  # dihedral effect
    assert v["Clp"] < 0 and v["Cmq"] < 0 and v["Cnr"] < 0  # damping
    assert v["Clda"] > 0 > v["Cmde"] and v["Cndr"] < 0  # sna's control signs
    assert 0.05 < v["neutral_point_aft_ac_mac"] - 0.0 < 0.5


def test_mass_breakdown(aero: ModuleType, derived) -> None:
    m = derived.mass
    assert sum(p[1] for p in m.parts) == pytest.approx(4.0)
    assert m.empty_kg == pytest.approx(4.0)
    assert m.cg_m[0] == pytest.approx(derived.values["x_cg_m"], abs=1e-9)
    inertia = np.array([[m.ixx, 0, -m.ixz], [0, m.iyy, 0], [-m.ixz, 0, m.izz]])
    assert np.all(np.linalg.eigvalsh(inertia) > 0)
    assert m.izz < m.ixx + m.iyy  # triangle inequality of a real body
    assert 0.0 < derived.values["battery_x_m"] < aero.AIRFRAME.pod_length_m


def test_jsbsim_reads_the_derived_mass_and_inertia(derived) -> None:
    """The derived empty mass properties come back from JSBSim in SI with the textbook Ixz
    sign; the payload at the CG adds its mass and almost no inertia."""
    m = derived.mass
    with (
        JSBSimFDM(FdmConfig(payload_kg=0.0)) as empty,
        JSBSimFDM(FdmConfig(payload_kg=1.0)) as full,
    ):
        assert empty.mass_kg == pytest.approx(m.empty_kg, abs=1e-6)
        assert full.mass_kg == pytest.approx(m.empty_kg + 1.0, abs=1e-6)
        # (JSBSim converts KG*M2 with a 5-digit factor: 1e-4 relative)
        assert empty.inertia_kgm2() == pytest.approx((m.ixx, m.iyy, m.izz, m.ixz), rel=5e-4)
        for e, f in zip(empty.inertia_kgm2(), full.inertia_kgm2(), strict=True):
            assert f == pytest.approx(e, abs=0.005)


def test_bem_static_figure_of_merit(prop: ModuleType) -> None:
    """Oracle: momentum theory bounds the static efficiency, FM = CT^1.5/(sqrt(pi/2) CP) < 1."""
    ct, cp = prop.prop_coefficients(prop.PROP, 0.0)
    fm = ct**1.5 / (math.sqrt(math.pi / 2) * cp)
    assert 0.45 < fm < 0.85


def test_bem_zero_thrust_advance_ratio(prop: ModuleType) -> None:
    """Oracle: thrust vanishes near where the 75 % station meets the flow at its zero-lift
    angle, J0 = 0.75 pi tan(beta_75 - alpha_L0)."""
    p = prop.PROP
    r75 = 0.75 * p.diameter_m / 2
    beta = math.atan(p.pitch_m / (2 * math.pi * r75))
    j0 = 0.75 * math.pi * math.tan(beta - p.zero_lift_rad)
    j = np.linspace(0.6, 0.9, 31)
    ct = np.array([prop.prop_coefficients(p, float(x))[0] for x in j])
    j_zero = float(np.interp(0.0, ct[::-1], j[::-1]))
    assert j_zero == pytest.approx(j0, abs=0.05)


def test_bem_efficiency_curve(prop: ModuleType, thrust_map) -> None:
    tm = thrust_map
    j = prop.ADVANCE_RATIOS
    eta = np.where(tm.cp > 0, tm.ct * j / np.where(tm.cp > 0, tm.cp, 1), 0)
    assert np.all(np.diff(tm.ct) < 0)  # thrust falls with advance ratio
    assert 0.6 < eta.max() < 0.85
    assert 0.4 < j[int(np.argmax(eta))] < 0.7


def test_motor_prop_map_is_monotonic_and_physical(prop: ModuleType, thrust_map) -> None:
    tm = thrust_map
    producing = tm.thrust_n[:, :-1] > 0  # driving states: more throttle, more thrust and power
    assert np.all(np.diff(tm.thrust_n, axis=1)[producing] > 0)
    assert np.all(np.diff(tm.battery_power_w, axis=1)[producing] > 0)
    assert np.all(tm.battery_power_w[:, :-1][producing] > prop.AVIONICS_POWER_W)
    # fixed prop, ESC with synchronous rectification (issue 12 item 2): at throttle 0 in the
    # airstream the prop windmills against the shorted motor and drags, more with speed; at a
    # standstill nothing turns
    idle = tm.thrust_n[:, 0]
    assert idle[0] == 0.0
    assert np.all(idle[1:] < 0.0) and np.all(np.diff(idle[1:]) < 0.0)
    assert np.all(tm.battery_power_w[:, 0] == prop.AVIONICS_POWER_W)  # no duty: no current
    # the windmill brake state brakes harder than the shorted motor, and regenerates
    i20 = list(tm.airspeeds_mps).index(20.0)
    assert tm.thrust_n[i20].min() < idle[i20] < 0.0
    assert tm.battery_power_w[i20].min() < prop.AVIONICS_POWER_W
    # propulsive efficiency T V / P below prop x motor x ESC, above a sane floor at cruise
    i = list(tm.airspeeds_mps).index(16.0)
    electric = tm.battery_power_w[i] - prop.AVIONICS_POWER_W
    driving = (tm.thrust_n[i] > 0.0) & (electric > 1.0)  # not the windmilling states
    useful = tm.thrust_n[i][driving] * 16.0 / electric[driving]
    assert useful.max() < 0.8 * prop.ESC_EFFICIENCY
    assert useful.max() > 0.45
