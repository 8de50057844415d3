"""The JSBSim adapter: the P 200 6-DOF model behind the :class:`~sna.dynamics.interface.Dynamics`
protocol. The only module of sna that imports ``jsbsim``.

Outside this module everything is SI, radians and the scenario's local ENU frame (x east,
y north, z up about the scenario origin). Inside, JSBSim works in feet, slugs and geodetic
coordinates on the WGS84 Earth; the conversion to ENU is the linear map at the origin
(east = dlon (N0 + h0) cos lat0, north = dlat (M0 + h0), with N0, M0 the WGS84 radii of
curvature there) and up = h_msl - h0, the height above the origin (so the ground stays flat at
up = 0, as sna's world assumes). The horizontal scale is exact at the origin and changes by
tan(lat0) dnorth / R away from it (0.2 % 10 km north of a 52 deg origin). The map is applied the
same way in both directions, so a position set through :meth:`JSBSimFDM.trim` reads back exactly.

Each :class:`JSBSimFDM` runs in its own temporary directory (JSBSim's root and output path), so
no file appears in the user's working directory. The JSBSim banner is silenced
(``JSBSIM_DEBUG=0`` before the first ``FGFDMExec``) and JSBSim's messages go to the Python
logger ``sna.dynamics.jsbsim_fdm.jsbsim`` (JSBSim errors at WARNING, warnings at INFO, the rest
at DEBUG: the errors that matter surface as sna exceptions anyway).

Propulsion is the thrust map of ``aircraft/p200/Systems/thrust_map.xml`` (see
``aircraft/p200/README.md``): ``propulsion/p200/thrust-n`` and ``propulsion/p200/battery-power-w``
are functions of throttle, airspeed and density, so trim and linearization see no rotor state.
The battery is :class:`sna.dynamics.battery.BatteryPack`, integrated here once per step; when it
is empty the motor is cut (``propulsion/p200/motor-enabled`` = 0) and thrust ends.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import tempfile
import time
import weakref
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import ClassVar
from xml.etree import ElementTree

import numpy as np

from sna.dynamics.battery import DEFAULT_USABLE_CAPACITY_WH, BatteryPack, Discharge
from sna.dynamics.interface import (
    SERVO_LAG_S,
    SERVO_RATE_NORM_PER_S,
    AircraftState,
    SurfaceCommand,
)
from sna.errors import AircraftFileError, SimulationDiverged, TrimError
from sna.randomness import stream_int

os.environ.setdefault("JSBSIM_DEBUG", "0")  # before the first FGFDMExec: no banner

import jsbsim  # (after setting the environment variable)

__all__ = [
    "LATERAL_STATES",
    "LONGITUDINAL_STATES",
    "FdmConfig",
    "JSBSimFDM",
    "LinearModel",
    "TrimPoint",
    "Turbulence",
    "bare_cpu_seconds_per_step",
    "bare_step_seconds",
    "default_aircraft_root",
]

_LOG = logging.getLogger(__name__)
_JSBSIM_LOG = logging.getLogger(__name__ + ".jsbsim")

FT_M = 0.3048
LBF_N = 4.4482216152605
KG_LB = 0.45359237
SLUGFT2_KGM2 = 1.3558179483314
_WGS84_A_M = 6378137.0
_WGS84_E2 = 6.69437999014e-3
_TWO_PI = 2.0 * math.pi
_PI = math.pi
_isfinite = math.isfinite
_new_state = tuple.__new__  # builds the NamedTuple without its Python-level __new__

#: JSBSim's trim modes used here.
_TRIM_FULL = 1
_TRIM_TURN = 5


def default_aircraft_root() -> Path:
    """The repository's ``aircraft/`` folder (holding ``p200/p200.xml``), found from this file."""
    return Path(__file__).resolve().parents[2] / "aircraft"


class Turbulence(Enum):
    """Turbulence through JSBSim's MIL-F-8785C (Dryden, "milspec") model.

    The value is (JSBSim's probability-of-exceedance index, used above 2000 ft: 3 light,
    4 moderate, 6 severe; wind speed at 20 ft AGL in m/s, which sets the intensity below
    1000 ft AGL, MIL-F-8785C fig. 11: light 15 kt, moderate 30 kt, severe 45 kt).
    """

    NONE = (0, 0.0)
    LIGHT = (3, 15 * 0.514444)
    MODERATE = (4, 30 * 0.514444)
    SEVERE = (6, 45 * 0.514444)


@dataclass(frozen=True, slots=True)
class FdmConfig:
    """How to build one flight-dynamics model.

    ``rate_hz``: the integration rate. 120 Hz is the default: it is stable for this 5 kg
    airframe (fastest pole, the roll subsidence, -19 1/s at 20 m/s: |lambda| dt = 0.16), a step
    costs only ~6 µs (1/1300 of real time), and the benchmarks compare at 120 Hz. Accuracy,
    measured on this model against 960 Hz for a ±0.5 aileron doublet and a -0.2 elevator pulse
    at 20 m/s: peak roll rate within 3.4 %, peak pitch rate within 0.6 % (240 Hz: 1.4 % and
    0.3 %); right after a step input the fast roll response lags by about half a step. Use
    240 Hz where roll-rate transients matter to the percent.

    ``origin_*``: the scenario's ENU origin (geodetic WGS84 latitude/longitude in degrees, as
    typed in the scenario file, and its altitude MSL, which is also the terrain elevation that
    JSBSim's contact points see). Default: Braunschweig (the P 200's home), 80 m MSL.

    ``wind_from_rad``: direction the wind blows FROM, clockwise from north; ``wind_speed_mps``
    its speed (steady, uniform). ``turbulence`` adds JSBSim's Dryden turbulence, seeded from
    ``seed`` through the named stream ``"jsbsim"``.
    """

    model: str = "p200"
    aircraft_root: Path | None = None
    rate_hz: float = 120.0
    payload_kg: float = 1.0
    origin_lat_deg: float = 52.3192
    origin_lon_deg: float = 10.5568
    origin_alt_msl_m: float = 80.0
    wind_from_rad: float = 0.0
    wind_speed_mps: float = 0.0
    turbulence: Turbulence = Turbulence.NONE
    seed: int = 0
    battery_capacity_wh: float = DEFAULT_USABLE_CAPACITY_WH
    propulsion_properties: tuple[str, str, str] = (
        "propulsion/p200/thrust-n",
        "propulsion/p200/battery-power-w",
        "propulsion/p200/motor-enabled",
    )
    """JSBSim names of (thrust, battery power, motor switch): the aircraft manifest's
    ``[properties]`` (:mod:`sna.aircraft`)."""
    battery_initial_soc: float = 1.0
    voltage_ratio_property: str | None = "propulsion/p200/voltage-ratio"
    """JSBSim property that receives the pack's terminal voltage / nominal voltage each step
    (the thrust map's motor sees throttle x that voltage); None: the model flies at the
    nominal voltage."""
    payload_power_w: float = 0.0
    """Electrical power of the sensors, drawn from the battery beside the model's own
    (propulsion and avionics)."""

    def __post_init__(self) -> None:
        if not (self.rate_hz > 0.0 and math.isfinite(self.rate_hz)):
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz}")
        if not (0.0 <= self.payload_kg <= 1.0):
            raise ValueError(f"payload_kg must be between 0 and 1, got {self.payload_kg}")
        if not (self.wind_speed_mps >= 0.0 and math.isfinite(self.wind_speed_mps)):
            raise ValueError(f"wind_speed_mps must be >= 0, got {self.wind_speed_mps}")
        if not -90.0 < self.origin_lat_deg < 90.0:
            raise ValueError(f"origin_lat_deg must be in (-90, 90), got {self.origin_lat_deg}")
        for name in ("origin_lon_deg", "origin_alt_msl_m", "wind_from_rad"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")


@dataclass(frozen=True, slots=True)
class TrimPoint:
    """A trimmed (steady) flight condition. SI units, radians, normalized controls.

    ``thrust_n`` along the body x axis; ``lift_n``/``drag_n`` the aerodynamic forces
    perpendicular/parallel to the relative wind (thrust excluded), so ``lift_n / drag_n`` is the
    airframe's glide ratio at this condition. ``battery_power_w`` is the electrical power drawn
    from the pack (motor through the ESC plus the avionics).
    """

    airspeed_mps: float
    alt_msl_m: float
    heading_rad: float
    flight_path_rad: float
    bank_rad: float
    alpha_rad: float
    beta_rad: float
    pitch_rad: float
    throttle_norm: float
    elevator_norm: float
    aileron_norm: float
    rudder_norm: float
    thrust_n: float
    lift_n: float
    drag_n: float
    battery_power_w: float
    mass_kg: float

    @property
    def lift_to_drag(self) -> float:
        """Aerodynamic lift over drag at this condition."""
        return self.lift_n / self.drag_n

    @property
    def command(self) -> SurfaceCommand:
        """The trimmed controls as the command that holds this condition."""
        return SurfaceCommand(
            self.aileron_norm, self.elevator_norm, self.rudder_norm, self.throttle_norm
        )


@dataclass(frozen=True, slots=True)
class LinearModel:
    """x' = A x + B u, y = C x + D u about a trim point, SI units.

    States (and outputs, y = x): ``airspeed_mps, alpha_rad, pitch_rad, q_radps, beta_rad,
    roll_rad, p_radps, heading_rad, r_radps, north_m, east_m, alt_msl_m`` (deviations from
    ``x0``; north/east in the local tangent plane, p, q, r body FRD rates). Inputs:
    ``throttle_norm, aileron_norm, elevator_norm, rudder_norm`` (signs as in
    :mod:`sna.dynamics.interface`: positive aileron rolls right, positive elevator pitches nose
    down, positive rudder yaws nose left). From JSBSim's ``FGLinearization`` (central
    differences), converted from its feet-based units; a propeller ``Rpm`` state, if any,
    is dropped.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    x0: np.ndarray
    u0: np.ndarray

    def subsystem(self, states: tuple[str, ...], inputs: tuple[str, ...]) -> LinearModel:
        """The model restricted to ``states`` and ``inputs`` (e.g. the longitudinal part)."""
        si = [self.state_names.index(s) for s in states]
        ui = [self.input_names.index(u) for u in inputs]
        return LinearModel(
            A=self.A[np.ix_(si, si)],
            B=self.B[np.ix_(si, ui)],
            C=np.eye(len(si)),
            D=np.zeros((len(si), len(ui))),
            state_names=tuple(states),
            input_names=tuple(inputs),
            output_names=tuple(states),
            x0=self.x0[si],
            u0=self.u0[ui],
        )


LONGITUDINAL_STATES = ("airspeed_mps", "alpha_rad", "pitch_rad", "q_radps")
LATERAL_STATES = ("beta_rad", "roll_rad", "p_radps", "r_radps")

_JSB_STATES = {
    "Vt": ("airspeed_mps", FT_M),
    "Alpha": ("alpha_rad", 1.0),
    "Theta": ("pitch_rad", 1.0),
    "Q": ("q_radps", 1.0),
    "Beta": ("beta_rad", 1.0),
    "Phi": ("roll_rad", 1.0),
    "P": ("p_radps", 1.0),
    "Psi": ("heading_rad", 1.0),
    "R": ("r_radps", 1.0),
    "Latitude": ("north_m", None),  # scale: meridional radius
    "Longitude": ("east_m", None),  # scale: prime-vertical radius times cos(latitude)
    "Alt": ("alt_msl_m", FT_M),
}
_JSB_INPUTS = {
    "ThtlCmd": "throttle_norm",
    "DaCmd": "aileron_norm",
    "DeCmd": "elevator_norm",
    "DrCmd": "rudder_norm",
}


class _LoggingBridge(jsbsim.FGLogger):
    """Routes JSBSim's log records into Python ``logging`` (never the console)."""

    _LEVELS: ClassVar[dict[jsbsim.LogLevel, int]] = {
        jsbsim.LogLevel.FATAL: logging.WARNING,
        jsbsim.LogLevel.ERROR: logging.WARNING,
        jsbsim.LogLevel.WARN: logging.INFO,
    }

    def __init__(self) -> None:
        super().__init__()
        self._level = logging.DEBUG
        self._parts: list[str] = []
        self._where = ""
        self.quiet = False  # while True: all records at DEBUG, warnings/errors kept in ``captured``
        self.captured: list[str] = []

    def set_level(self, level: jsbsim.LogLevel) -> None:
        self._level = self._LEVELS.get(level, logging.DEBUG)
        self._parts = []
        self._where = ""

    def file_location(self, filename: str, line: int) -> None:
        self._where = f"{filename}:{line}: "

    def message(self, message: str) -> None:
        self._parts.append(message)

    def format(self, format: jsbsim.LogFormat) -> None:
        pass

    def flush(self) -> None:
        text = " ".join("".join(self._parts).split())
        self._parts = []
        if not text:
            return
        level = self._level
        if self.quiet:
            if level >= logging.INFO:  # JSBSim warnings and errors explain a failure
                self.captured.append(text)
            level = logging.DEBUG
        _JSBSIM_LOG.log(level, "%s%s", self._where, text)


_BRIDGE = _LoggingBridge()


def _install_logger() -> None:
    # The logger is thread-local in JSBSim: install it in every thread that builds an FDM.
    if jsbsim.get_logger() is not _BRIDGE:
        jsbsim.set_logger(_BRIDGE)


class JSBSimFDM:
    """One P 200 (or other JSBSim model) flying in its own sandbox. Implements ``Dynamics``.

    Typical use::

        fdm = JSBSimFDM(FdmConfig(payload_kg=1.0))
        tp = fdm.trim(east_m=0, north_m=0, alt_msl_m=180, heading_rad=0, airspeed_mps=20)
        state = fdm.step(SurfaceCommand(tp.aileron_norm, tp.elevator_norm, tp.rudder_norm,
                                        tp.throttle_norm))
        fdm.close()

    The model must be trimmed (:meth:`trim`) before it is stepped. Not thread-safe; one
    instance per thread or process.
    """

    def __init__(self, config: FdmConfig | None = None) -> None:
        self.config = config = config or FdmConfig()
        root = (config.aircraft_root or default_aircraft_root()).resolve()
        self.model_file = root / config.model / f"{config.model}.xml"
        if not self.model_file.is_file():
            raise AircraftFileError(f"{self.model_file}: aircraft file not found")
        self._dt = 1.0 / config.rate_hz
        self._battery = BatteryPack.with_usable_wh(
            config.battery_capacity_wh, config.battery_initial_soc
        )
        self._discharge = Discharge(self._battery)  # its per-step arithmetic
        self._sandbox = Path(tempfile.mkdtemp(prefix="sna-jsbsim-"))
        self._finalizer = weakref.finalize(self, shutil.rmtree, self._sandbox, ignore_errors=True)
        fdm = self._load_model(root)
        self._fdm = fdm
        fdm.set_dt(self._dt)
        fdm["inertia/pointmass-weight-lbs[0]"] = config.payload_kg / KG_LB
        fdm["simulation/randomseed"] = stream_int(config.seed, "jsbsim")
        wind_to = config.wind_from_rad + math.pi  # the air moves toward wind_to
        self._wind_ned_fps = (
            config.wind_speed_mps * math.cos(wind_to) / FT_M,
            config.wind_speed_mps * math.sin(wind_to) / FT_M,
        )
        severity, w20_mps = config.turbulence.value
        self._turb_type = 0 if config.turbulence is Turbulence.NONE else 3  # 3: MIL-F-8785C
        fdm["atmosphere/turb-type"] = self._turb_type
        if self._turb_type:
            fdm["atmosphere/turbulence/milspec/severity"] = severity
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = w20_mps / FT_M
        # local tangent-plane map at the origin
        lat0 = math.radians(config.origin_lat_deg)
        s2 = math.sin(lat0) ** 2
        w = math.sqrt(1.0 - _WGS84_E2 * s2)
        self._lat0, self._lon0 = lat0, math.radians(config.origin_lon_deg)
        self._h0_m = config.origin_alt_msl_m
        self._m_per_rad_lat = _WGS84_A_M * (1.0 - _WGS84_E2) / w**3 + self._h0_m
        self._m_per_rad_lon = (_WGS84_A_M / w + self._h0_m) * math.cos(lat0)
        fdm["ic/terrain-elevation-ft"] = self._h0_m / FT_M
        self._energy_used_wh = 0.0
        self._charge_used_ah = 0.0
        self._motor_on = not self._battery.is_empty(0.0)
        self._h_per_step = self._dt / 3600.0
        self._payload_w = config.payload_power_w
        self._nominal_v = self._battery.nominal_voltage_v
        self._voltage_ratio = math.nan  # written before the first step
        self._available_ah = self._battery.available_ah
        self._soc = self._battery.soc(0.0)  # the reported state of charge after the last step
        fdm["ic/h-sl-ft"] = (self._h0_m + 100.0) / FT_M
        fdm["ic/vt-fps"] = 20.0 / FT_M
        try:  # brings the mass model (payload) and the derived properties up to date
            fdm.run_ic()
        except Exception as error:
            self.close()
            raise AircraftFileError(f"{self.model_file}: cannot initialize: {error}") from error
        self._trimmed = False
        self._last_command: tuple[float, ...] = ()
        self._clipped = (0.0, 0.0, 0.0, 0.0)
        # servo positions (aileron, elevator, rudder), normalized; exact discretization of the
        # first-order lag at the FDM step, then the rate limit
        self._servo = (0.0, 0.0, 0.0)
        self._servo_k = 1.0 - math.exp(-self._dt / SERVO_LAG_S)
        self._servo_step = SERVO_RATE_NORM_PER_S * self._dt
        self._bind_nodes()

    def _load_model(self, root: Path) -> jsbsim.FGFDMExec:
        """Load ``config.model`` from the aircraft folder ``root`` into a new JSBSim executive
        working in the sandbox; closes this instance and raises :class:`AircraftFileError` when
        the model cannot be loaded or reads properties that nobody defines."""
        config = self.config
        referenced = _referenced_properties(self.model_file)  # also: XML errors, missing files
        _install_logger()
        _BRIDGE.quiet, _BRIDGE.captured = True, []  # load messages go into the error, if any
        try:
            fdm = jsbsim.FGFDMExec(str(self._sandbox))
            fdm.set_output_path(str(self._sandbox))
            fdm.set_aircraft_path(str(root))
            fdm.set_engine_path(str(root))
            fdm.set_systems_path(str(root))
            loaded = fdm.load_model(config.model)
        except Exception as error:  # JSBSim raises on some malformed XML
            self.close()
            detail = " ".join("; ".join([*_BRIDGE.captured, str(error)]).split())
            raise AircraftFileError(f"{self.model_file}: cannot load: {detail}") from error
        finally:
            _BRIDGE.quiet = False
        if not loaded:
            self.close()
            detail = " ".join(("; ".join(_BRIDGE.captured) or "JSBSim rejected the model").split())
            raise AircraftFileError(f"{self.model_file}: cannot load: {detail}")
        pm = fdm.get_property_manager()
        missing = sorted(n for n in referenced if not pm.hasNode(n))
        if missing:
            # JSBSim aborts the whole process when it evaluates, or merely destroys, a model
            # that reads a property nobody defines: define them before letting go of it.
            for name in missing:
                pm.get_node(name, True)
            self.close()
            raise AircraftFileError(
                f"{self.model_file}: unknown JSBSim propert{'y' if len(missing) == 1 else 'ies'} "
                + ", ".join(missing)
            )
        return fdm

    # ------------------------------------------------------------------ properties
    def _bind_nodes(self) -> None:
        pm = self._fdm.get_property_manager()

        def node(name: str) -> jsbsim.FGPropertyNode:
            n = pm.get_node(name)
            if n is None:
                raise AircraftFileError(f"{self.model_file}: property {name} missing")
            return n

        self._set_aileron = node("fcs/aileron-cmd-norm").set_double_value
        self._set_elevator = node("fcs/elevator-cmd-norm").set_double_value
        self._set_rudder = node("fcs/rudder-cmd-norm").set_double_value
        self._set_throttle = node("fcs/throttle-cmd-norm").set_double_value
        _thrust, power, motor = self.config.propulsion_properties
        self._set_motor = node(motor).set_double_value
        voltage = self.config.voltage_ratio_property
        self._set_voltage = None if voltage is None else node(voltage).set_double_value
        self._get_power = node(power).get_double_value
        names = (
            "simulation/sim-time-sec",
            "position/lat-geod-rad",
            "position/long-gc-rad",
            "position/h-sl-ft",
            "velocities/v-east-fps",
            "velocities/v-north-fps",
            "velocities/v-down-fps",
            "attitude/phi-rad",
            "attitude/theta-rad",
            "attitude/psi-rad",
            "velocities/p-rad_sec",
            "velocities/q-rad_sec",
            "velocities/r-rad_sec",
            "velocities/vt-fps",
            "aero/alpha-rad",
            "aero/beta-rad",
        )
        self._getters = tuple(node(n).get_double_value for n in names)
        self._run = self._fdm.run

    @property
    def dt_s(self) -> float:
        """The integration step, s (1 / ``rate_hz``)."""
        return self._dt

    @property
    def battery(self) -> BatteryPack:
        """The battery pack model."""
        return self._battery

    @property
    def energy_used_wh(self) -> float:
        """Energy drawn from the pack since construction, Wh."""
        return self._energy_used_wh

    @property
    def mass_kg(self) -> float:
        """Total mass (airframe + payload), kg."""
        return self._fdm["inertia/mass-slugs"] * 14.59390294

    def inertia_kgm2(self) -> tuple[float, float, float, float]:
        """(Ixx, Iyy, Izz, Ixz) about the CG in body axes, kg·m², payload included.

        Ixz is the textbook product of inertia, the integral of x z dm (Etkin's sign); JSBSim's
        ``inertia/ixz-slugs_ft2`` is the tensor element, its negative.
        """
        f = self._fdm
        return (
            f["inertia/ixx-slugs_ft2"] * SLUGFT2_KGM2,
            f["inertia/iyy-slugs_ft2"] * SLUGFT2_KGM2,
            f["inertia/izz-slugs_ft2"] * SLUGFT2_KGM2,
            -f["inertia/ixz-slugs_ft2"] * SLUGFT2_KGM2,
        )

    def property_value(self, name: str) -> float:
        """Read any JSBSim property (JSBSim units; for diagnostics and the datasheet)."""
        return float(self._fdm[name])

    # ------------------------------------------------------------------ state
    def state(self) -> AircraftState:
        """The current state (no stepping), SI units and the scenario ENU frame."""
        (t, lat, lon, h_ft, ve, vn, vd, phi, theta, psi, p, q, r, vt, alpha, beta) = (
            g() for g in self._getters
        )
        dlon = lon - self._lon0
        if dlon > math.pi:
            dlon -= _TWO_PI
        elif dlon < -math.pi:
            dlon += _TWO_PI
        if psi > math.pi:
            psi -= _TWO_PI
        h_m = h_ft * FT_M
        f = self._fdm
        return AircraftState(
            t,
            dlon * self._m_per_rad_lon,
            (lat - self._lat0) * self._m_per_rad_lat,
            h_m - self._h0_m,
            ve * FT_M,
            vn * FT_M,
            -vd * FT_M,
            phi,
            theta,
            psi,
            p,
            q,
            r,
            vt * FT_M,
            alpha,
            beta,
            h_m,
            f["fcs/aileron-cmd-norm"],
            f["fcs/elevator-cmd-norm"],
            f["fcs/rudder-cmd-norm"],
            f["fcs/throttle-cmd-norm"] if self._motor_on else 0.0,
            self._battery.soc(self._charge_used_ah),
            self._get_power() + self._payload_w,
            self._energy_used_wh,
        )

    def step(self, command: SurfaceCommand) -> AircraftState:
        """Advance one step of :attr:`dt_s` with ``command`` held; return the new state.

        Commands are clipped to their ranges (surfaces [-1, 1], throttle [0, 1]); the surfaces
        then follow through servos (first-order lag ``SERVO_LAG_S``, rate limit
        ``SERVO_RATE_NORM_PER_S``, :mod:`sna.dynamics.interface`), and the state reports the
        servos' positions; once the battery is empty the motor is off whatever the throttle
        says. The battery is drained by the power drawn during the step. Raises
        :class:`SimulationDiverged` when JSBSim fails or the state is not finite.
        """
        if command != self._last_command:
            a, e, r, t = command
            a = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)
            e = -1.0 if e < -1.0 else (1.0 if e > 1.0 else e)
            r = -1.0 if r < -1.0 else (1.0 if r > 1.0 else r)
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            self._set_throttle(t)
            self._last_command = command
            self._clipped = (a, e, r, t)
        else:
            a, e, r, t = self._clipped
        # the servos: first-order lag and rate limit, then the surfaces' positions go to JSBSim
        # (setting a property costs more than comparing: only moving servos are written)
        servo = self._servo
        if servo[0] != a or servo[1] != e or servo[2] != r:
            a, e, r = self._move_servos(a, e, r)
        else:
            a, e, r = servo
        try:
            ok = self._run()
        except Exception as error:
            raise SimulationDiverged(f"JSBSim failed: {error}") from error
        if not ok:
            raise SimulationDiverged("JSBSim stopped the run")
        power_w = self._get_power() + self._payload_w
        self._drain(power_w)
        return self._stepped_state(a, e, r, t, power_w, self._energy_used_wh)

    def _drain(self, power_w: float) -> None:
        """The battery after a step at ``power_w``: charge and energy drawn, the motor cut
        when it is empty, and the terminal voltage the motor sees in the next step (the
        arithmetic of :meth:`BatteryPack.drain`, ``terminal_voltage_v`` and ``soc`` in one
        :meth:`Discharge.step`)."""
        charge, volts, self._soc = self._discharge.step(self._charge_used_ah, power_w, self._dt)
        self._charge_used_ah = charge
        if power_w > 0.0:
            self._energy_used_wh += power_w * self._h_per_step
        if charge >= self._available_ah:  # BatteryPack.is_empty
            self._cut_motor()
        if self._set_voltage is not None:  # _write_voltage with the voltage known
            ratio = volts / self._nominal_v
            if not abs(ratio - self._voltage_ratio) <= 1e-6:
                self._voltage_ratio = ratio
                self._set_voltage(ratio)

    def _write_voltage(self, power_w: float) -> None:
        """The pack's terminal voltage at ``power_w`` to the thrust map, as a ratio to the
        nominal voltage (written only when it moves by more than 1e-6: property writes cost)."""
        if self._set_voltage is None:
            return
        ratio = self._battery.terminal_voltage_v(self._charge_used_ah, power_w) / self._nominal_v
        if not abs(ratio - self._voltage_ratio) <= 1e-6:
            self._voltage_ratio = ratio
            self._set_voltage(ratio)

    def _stepped_state(
        self, a: float, e: float, r: float, t: float, power_w: float, used_wh: float
    ) -> AircraftState:
        """The state just after :meth:`step`, read from JSBSim and converted to SI and the
        scenario ENU frame; ``a, e, r``: the servos' positions, ``t``: the clipped throttle
        (normalized), ``power_w``: the battery power of the step (W), ``used_wh``: the energy drawn
        from the pack (Wh). Raises :class:`SimulationDiverged` on a non-finite state."""
        (
            g_t,
            g_lat,
            g_lon,
            g_h,
            g_ve,
            g_vn,
            g_vd,
            g_phi,
            g_th,
            g_psi,
            g_p,
            g_q,
            g_r,
            g_vt,
            g_a,
            g_b,
        ) = self._getters
        tt, lat, lon, h_ft, ve, vn, vd = g_t(), g_lat(), g_lon(), g_h(), g_ve(), g_vn(), g_vd()
        phi, theta, psi, p, q, rr = g_phi(), g_th(), g_psi(), g_p(), g_q(), g_r()
        # the integrated states: a NaN force or moment shows in them within the step
        if not _isfinite(lat + lon + h_ft + ve + vn + vd + phi + theta + psi + p + q + rr):
            raise SimulationDiverged(f"non-finite state at t = {tt:.3f} s")
        dlon = lon - self._lon0
        if dlon > _PI:
            dlon -= _TWO_PI
        elif dlon < -_PI:
            dlon += _TWO_PI
        if psi > _PI:
            psi -= _TWO_PI
        h_m = h_ft * FT_M
        return _new_state(
            AircraftState,
            (
                tt,
                dlon * self._m_per_rad_lon,
                (lat - self._lat0) * self._m_per_rad_lat,
                h_m - self._h0_m,
                ve * FT_M,
                vn * FT_M,
                -vd * FT_M,
                phi,
                theta,
                psi,
                p,
                q,
                rr,
                g_vt() * FT_M,
                g_a(),
                g_b(),
                h_m,
                a,
                e,
                r,
                t if self._motor_on else 0.0,
                self._soc,
                power_w,
                used_wh,
            ),
        )

    def _move_servos(self, a: float, e: float, r: float) -> tuple[float, float, float]:
        """One step of the three servos toward (a, e, r); their new positions (each: the lag's
        step, rate-limited, snapped to the target within 1e-12, written when it moved)."""
        k, step = self._servo_k, self._servo_step
        pa, pe, pr = self._servo
        d = a - pa
        delta = d * k
        delta = -step if delta < -step else (step if delta > step else delta)
        na = pa + (d if abs(d) <= 1e-12 else delta)
        if na != pa:
            self._set_aileron(na)
        d = e - pe
        delta = d * k
        delta = -step if delta < -step else (step if delta > step else delta)
        ne = pe + (d if abs(d) <= 1e-12 else delta)
        if ne != pe:
            self._set_elevator(ne)
        d = r - pr
        delta = d * k
        delta = -step if delta < -step else (step if delta > step else delta)
        nr = pr + (d if abs(d) <= 1e-12 else delta)
        if nr != pr:
            self._set_rudder(nr)
        self._servo = servo = (na, ne, nr)
        return servo

    def _cut_motor(self) -> None:
        """The battery is empty: motor off for good."""
        if self._motor_on:
            self._motor_on = False
            self._set_motor(0.0)
            _LOG.info(
                "battery empty at t = %.2f s: motor off", self._fdm["simulation/sim-time-sec"]
            )

    # ------------------------------------------------------------------ trim
    def trim(
        self,
        *,
        east_m: float = 0.0,
        north_m: float = 0.0,
        alt_msl_m: float,
        heading_rad: float,
        airspeed_mps: float,
        flight_path_rad: float = 0.0,
        bank_rad: float = 0.0,
    ) -> TrimPoint:
        """Put the aircraft at a position (ENU m, altitude MSL m), heading (rad, clockwise from
        north) and true airspeed (m/s), and trim it: steady straight flight on the flight-path
        angle ``flight_path_rad`` (climb positive) or, with ``bank_rad`` != 0, a steady level
        coordinated turn at that bank (positive right). Uses JSBSim's full / turn trim; the
        trimmed controls become the held commands (trim offsets folded in). The trim is done in
        the air mass (calm air, no turbulence); with a steady wind the trimmed state is then
        re-initialized with ground velocity = air velocity + wind, so airspeed, alpha and beta
        are the trimmed ones and ``heading_rad`` is where the nose points (the course differs
        by the drift). Simulation time and battery are not reset. Raises :class:`TrimError`
        when no trim is found (below the stall speed, above the top speed, a descent steeper
        than the glide, a turn tighter than the stall allows).
        """
        f = self._fdm
        values = (east_m, north_m, alt_msl_m, heading_rad, airspeed_mps, flight_path_rad, bank_rad)
        if not all(math.isfinite(v) for v in values) or airspeed_mps <= 0.0:
            raise TrimError(f"trim needs finite values and airspeed > 0, got {values}")
        self._set_trim_conditions(
            east_m, north_m, alt_msl_m, heading_rad, airspeed_mps, flight_path_rad, bank_rad
        )
        self._set_motor(1.0 if self._motor_on else 0.0)
        # the motor sees the pack's loaded voltage: trim at the open-circuit voltage, then once
        # more at the voltage under the trimmed power
        self._write_voltage(0.0)
        self._do_trim(airspeed_mps, alt_msl_m, flight_path_rad, bank_rad)
        before = self._voltage_ratio
        self._write_voltage(self._get_power() + self._payload_w)
        if self._voltage_ratio != before:
            self._do_trim(airspeed_mps, alt_msl_m, flight_path_rad, bank_rad)
        if self._wind_ned_fps != (0.0, 0.0):
            self._add_wind()
        elevator = _clip(f["fcs/elevator-cmd-norm"] + f["fcs/pitch-trim-cmd-norm"], -1.0, 1.0)
        aileron = _clip(f["fcs/aileron-cmd-norm"] + f["fcs/roll-trim-cmd-norm"], -1.0, 1.0)
        rudder = _clip(f["fcs/rudder-cmd-norm"] + f["fcs/yaw-trim-cmd-norm"], -1.0, 1.0)
        for name in ("fcs/pitch-trim-cmd-norm", "fcs/roll-trim-cmd-norm", "fcs/yaw-trim-cmd-norm"):
            f[name] = 0.0
        self._set_elevator(elevator)
        self._set_aileron(aileron)
        self._set_rudder(rudder)
        self._servo = (aileron, elevator, rudder)  # the servos rest at the trim
        self._last_command = ()  # the next step() writes its command whatever it is
        point = self._trim_point(heading_rad, flight_path_rad, elevator, aileron, rudder)
        throttle = point.throttle_norm
        numbers = [getattr(point, n) for n in TrimPoint.__slots__]
        if not all(math.isfinite(v) for v in numbers) or not (0.0 <= throttle <= 1.0):
            self._trimmed = False
            raise TrimError(f"trim at {airspeed_mps:.2f} m/s gave an invalid point: {point}")
        self._trimmed = True
        return point

    def _do_trim(
        self, airspeed_mps: float, alt_msl_m: float, flight_path_rad: float, bank_rad: float
    ) -> None:
        """JSBSim's trim from the initial conditions set; raises :class:`TrimError`."""
        f = self._fdm
        # A failed trim is an answer, not an incident: JSBSim's complaints go into the error.
        _BRIDGE.quiet, _BRIDGE.captured = True, []
        try:
            f.run_ic()
            f["propulsion/engine[0]/set-running"] = 1
            f.do_trim(_TRIM_TURN if bank_rad != 0.0 else _TRIM_FULL)
        except Exception as error:  # jsbsim.TrimFailureError and friends
            self._trimmed = False
            why = "; ".join(_BRIDGE.captured) or str(error)
            raise TrimError(
                f"no trim at {airspeed_mps:.2f} m/s, {alt_msl_m:.0f} m MSL, "
                f"flight path {math.degrees(flight_path_rad):.1f} deg, "
                f"bank {math.degrees(bank_rad):.1f} deg: {why}"
            ) from error
        finally:
            _BRIDGE.quiet = False
            f["atmosphere/turb-type"] = self._turb_type

    def _set_trim_conditions(
        self,
        east_m: float,
        north_m: float,
        alt_msl_m: float,
        heading_rad: float,
        airspeed_mps: float,
        flight_path_rad: float,
        bank_rad: float,
    ) -> None:
        """Write the initial conditions :meth:`trim` starts from (position ENU m, altitude MSL
        m, heading rad, true airspeed m/s, flight path rad, bank rad), in calm air (no wind, no
        turbulence), trim offsets zeroed."""
        f = self._fdm
        f["ic/lat-geod-rad"] = self._lat0 + north_m / self._m_per_rad_lat
        f["ic/long-gc-rad"] = self._lon0 + east_m / self._m_per_rad_lon
        f["ic/h-sl-ft"] = alt_msl_m / FT_M
        # Trim in the air mass: no wind, no turbulence (JSBSim 1.3.3's initial conditions mix
        # up the sign of the wind in the airspeed, so the wind is added after the trim).
        f["atmosphere/turb-type"] = 0
        f["ic/vw-mag-fps"] = 0.0
        # Order matters: setting beta re-derives the attitude, so the heading comes last.
        f["ic/vt-fps"] = airspeed_mps / FT_M
        f["ic/beta-rad"] = 0.0
        f["ic/phi-rad"] = bank_rad
        f["ic/theta-rad"] = 0.0
        f["ic/p-rad_sec"] = 0.0
        f["ic/q-rad_sec"] = 0.0
        f["ic/r-rad_sec"] = 0.0
        f["ic/gamma-rad"] = flight_path_rad
        f["ic/psi-true-rad"] = heading_rad % _TWO_PI
        for name in ("fcs/pitch-trim-cmd-norm", "fcs/roll-trim-cmd-norm", "fcs/yaw-trim-cmd-norm"):
            f[name] = 0.0

    def _trim_point(
        self,
        heading_rad: float,
        flight_path_rad: float,
        elevator: float,
        aileron: float,
        rudder: float,
    ) -> TrimPoint:
        """The :class:`TrimPoint` read from the trimmed model (SI units), with the requested
        heading and flight path (rad) and the held surface commands (normalized); lift and drag
        from the aerodynamic body forces in wind axes."""
        f = self._fdm
        throttle = f["fcs/throttle-cmd-norm"]
        alpha, beta = f["aero/alpha-rad"], f["aero/beta-rad"]
        fx, fz = f["forces/fbx-aero-lbs"] * LBF_N, f["forces/fbz-aero-lbs"] * LBF_N
        fy = f["forces/fby-aero-lbs"] * LBF_N
        ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
        lift = fx * sa - fz * ca
        drag = -(fx * ca * cb + fy * sb + fz * sa * cb)
        return TrimPoint(
            airspeed_mps=f["velocities/vt-fps"] * FT_M,
            alt_msl_m=f["position/h-sl-ft"] * FT_M,
            heading_rad=heading_rad,
            flight_path_rad=flight_path_rad,
            bank_rad=f["attitude/phi-rad"],
            alpha_rad=alpha,
            beta_rad=beta,
            pitch_rad=f["attitude/theta-rad"],
            throttle_norm=throttle,
            elevator_norm=elevator,
            aileron_norm=aileron,
            rudder_norm=rudder,
            thrust_n=f[self.config.propulsion_properties[0]],  # net: the prop drag included
            lift_n=lift,
            drag_n=drag,
            battery_power_w=self._get_power() + self._payload_w,
            mass_kg=self.mass_kg,
        )

    def _add_wind(self) -> None:
        """Re-initialize the trimmed state in the steady wind: same attitude, rates and air-
        relative velocity, ground velocity = air velocity + wind."""
        f = self._fdm
        wn, we = self._wind_ned_fps
        phi, theta, psi = f["attitude/phi-rad"], f["attitude/theta-rad"], f["attitude/psi-rad"]
        rates = (f["velocities/p-rad_sec"], f["velocities/q-rad_sec"], f["velocities/r-rad_sec"])
        air = (f["velocities/u-fps"], f["velocities/v-fps"], f["velocities/w-fps"])  # calm: air
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        # the wind (north, east, 0) in body axes: rows of the NED-to-body rotation
        wb = (
            ct * cp * wn + ct * sp * we,
            (sf * st * cp - cf * sp) * wn + (sf * st * sp + cf * cp) * we,
            (cf * st * cp + sf * sp) * wn + (cf * st * sp - sf * cp) * we,
        )
        f["ic/vw-mag-fps"] = math.hypot(wn, we)
        f["ic/vw-dir-deg"] = math.degrees(math.atan2(we, wn))  # JSBSim: direction it blows to
        f["ic/phi-rad"], f["ic/theta-rad"], f["ic/psi-true-rad"] = phi, theta, psi
        f["ic/u-fps"], f["ic/v-fps"], f["ic/w-fps"] = (a + w for a, w in zip(air, wb, strict=True))
        f["ic/p-rad_sec"], f["ic/q-rad_sec"], f["ic/r-rad_sec"] = rates
        f.run_ic()
        f["ic/vw-mag-fps"] = 0.0

    # ------------------------------------------------------------------ linearization
    def linearize(self) -> LinearModel:
        """The linear model about the current (trimmed) state, SI units (see
        :class:`LinearModel`). Call right after :meth:`trim`. The integration step is restored
        afterwards (JSBSim's linearization leaves it at 0)."""
        if not self._trimmed:
            raise TrimError("linearize() needs a successful trim() first")
        lat = self._fdm["position/lat-geod-rad"]
        try:
            lin = jsbsim.FGLinearization(self._fdm)
            a, b = np.array(lin.system_matrix), np.array(lin.input_matrix)
            c, d = np.array(lin.output_matrix), np.array(lin.feedforward_matrix)
            x0, u0 = np.array(lin.x0), np.array(lin.u0)
            x_names, u_names, y_names = lin.x_names, lin.u_names, lin.y_names
        finally:
            self._fdm.set_dt(self._dt)
        s2 = math.sin(lat) ** 2
        w = math.sqrt(1.0 - _WGS84_E2 * s2)
        h_m = self._fdm["position/h-sl-ft"] * FT_M
        radius = {
            "Latitude": _WGS84_A_M * (1.0 - _WGS84_E2) / w**3 + h_m,
            "Longitude": (_WGS84_A_M / w + h_m) * math.cos(lat),
        }

        def convert(names: tuple[str, ...]) -> tuple[list[int], list[str], np.ndarray]:
            keep, out, scale = [], [], []
            for i, n in enumerate(names):
                if n.startswith("Rpm"):
                    continue  # a propeller speed state is meaningless here (NOTES)
                if n not in _JSB_STATES:
                    raise TrimError(f"unexpected linearization state {n!r}")
                si_name, k = _JSB_STATES[n]
                keep.append(i)
                out.append(si_name)
                scale.append(radius[n] if k is None else k)
            return keep, out, np.array(scale)

        xi, xs, tx = convert(x_names)
        yi, ys, ty = convert(y_names)
        ui = list(range(len(u_names)))
        us = [_JSB_INPUTS.get(n, n) for n in u_names]
        a = a[np.ix_(xi, xi)] * tx[:, None] / tx[None, :]
        b = b[np.ix_(xi, ui)] * tx[:, None]
        c = c[np.ix_(yi, xi)] * ty[:, None] / tx[None, :]
        d = d[np.ix_(yi, ui)] * ty[:, None]
        return LinearModel(
            A=a,
            B=b,
            C=c,
            D=d,
            state_names=tuple(xs),
            input_names=tuple(us),
            output_names=tuple(ys),
            x0=x0[xi] * tx,
            u0=u0[ui],
        )

    # ------------------------------------------------------------------ life cycle
    def close(self) -> None:
        """Release JSBSim and remove the sandbox directory. Idempotent."""
        self._fdm = None  # type: ignore[assignment]
        self._finalizer()

    def __enter__(self) -> JSBSimFDM:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_PROPERTY_TAGS = frozenset({"property", "independentVar", "input"})


def _parse_xml(path: Path) -> ElementTree.Element:
    try:
        return ElementTree.parse(path).getroot()
    except ElementTree.ParseError as error:
        line, column = error.position
        raise AircraftFileError(f"{path}:{line}:{column}: not valid XML: {error.msg}") from None
    except OSError as error:
        raise AircraftFileError(f"{path}: cannot read: {error.strerror}") from None


def _referenced_properties(model_file: Path) -> set[str]:
    """Property names read by the aircraft file and the system/engine/thruster files it uses.

    Checks on the way that every file is well-formed XML and that every referenced file
    exists (JSBSim's own messages for those are vague or go missing).
    """
    model_dir = model_file.parent
    files = [model_file]
    root = _parse_xml(model_file)
    for element in root.iter():
        name = element.get("file")
        if name is None:
            continue
        if element.tag == "system":
            candidates = [model_dir / f"{name}.xml", model_dir / "Systems" / f"{name}.xml"]
        elif element.tag in ("engine", "thruster"):
            candidates = [model_dir / "Engines" / f"{name}.xml"]
        else:
            continue
        found = next((c for c in candidates if c.is_file()), None)
        if found is None:
            raise AircraftFileError(
                f"{candidates[-1]}: {element.tag} file not found (used by {model_file})"
            )
        files.append(found)
    names: set[str] = set()
    for path in files:
        tree = root if path == model_file else _parse_xml(path)
        for element in tree.iter():
            if element.tag in _PROPERTY_TAGS and element.text and element.text.strip():
                names.add(element.text.strip().lstrip("-"))
    return names


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def bare_step_seconds(n_steps: int = 20000, rate_hz: float = 120.0, block: int = 200) -> float:
    """Seconds per bare ``FGFDMExec.run()`` of the P 200 trimmed at 20 m/s, 100 m MSL, MTOW.

    The baseline other benchmarks divide by. Robust on a shared machine: after a warm-up,
    ``n_steps`` are timed in blocks of ``block`` steps (re-trimmed every 25 blocks, so the
    aircraft always flies the same calm trimmed condition) and the fastest block counts, i.e.
    the cost when no other process interrupted it. Time the other side of a ratio the same way.
    """
    if n_steps < block or block < 1:
        raise ValueError(f"need n_steps >= block >= 1, got {n_steps}, {block}")
    fdm = JSBSimFDM(FdmConfig(rate_hz=rate_hz, origin_alt_msl_m=0.0))
    try:
        run = fdm._fdm.run
        fdm.trim(alt_msl_m=100.0, heading_rad=0.0, airspeed_mps=20.0)
        for _ in range(block):  # warm-up
            run()
        best = math.inf
        for i in range(n_steps // block):
            if i % 25 == 0:
                fdm.trim(alt_msl_m=100.0, heading_rad=0.0, airspeed_mps=20.0)
            t0 = time.perf_counter()
            for _ in range(block):
                run()
            best = min(best, time.perf_counter() - t0)
        return best / block
    finally:
        fdm.close()


def bare_cpu_seconds_per_step(n_steps: int = 36000, rate_hz: float = 120.0) -> float:
    """CPU seconds (``time.process_time``) per bare ``FGFDMExec.run()`` of the P 200 trimmed at
    20 m/s, 100 m MSL, averaged over one block of ``n_steps`` (re-trimmed every 3000 steps so
    the aircraft stays in the same calm condition). The paired baseline of the closed-loop
    benchmarks: time it in the same process right beside the flight it is compared with."""
    if n_steps < 1:
        raise ValueError(f"need n_steps >= 1, got {n_steps}")
    fdm = JSBSimFDM(FdmConfig(rate_hz=rate_hz, origin_alt_msl_m=0.0))
    try:
        run = fdm._fdm.run
        fdm.trim(alt_msl_m=100.0, heading_rad=0.0, airspeed_mps=20.0)
        for _ in range(200):  # warm-up
            run()
        spent = 0.0
        done = 0
        while done < n_steps:
            fdm.trim(alt_msl_m=100.0, heading_rad=0.0, airspeed_mps=20.0)
            block = min(3000, n_steps - done)
            t0 = time.process_time()
            for _ in range(block):
                run()
            spent += time.process_time() - t0
            done += block
        return spent / n_steps
    finally:
        fdm.close()
