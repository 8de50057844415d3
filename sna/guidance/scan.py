"""The steady-drift scan: a periodic heading weave that sweeps the laser across the corridor
ahead (issue 4, section 4; our reading of section III's "steady drift manoeuvre").

The RS 400 (Table 1) measures one point on the body x-axis. Flying straight, it looks along one
line: an obstacle that does not sit on the path's centre line is never seen. The weave turns the
aircraft's course periodically about the path tangent, so the beam sweeps sideways while the
aircraft keeps its path. It enters the guidance as the course offset of
:func:`sna.guidance.path_follower.follower_step` (``course_offset_rad``)::

    offset(t) = A sin(2 pi (t - t_start) / T)        for t_start <= t < t_stop, else 0

with ``A`` = :attr:`ScanParams.amplitude_rad` and ``T`` = :attr:`ScanParams.period_s`.

Phase (fixed): the offset is zero at ``t_start`` and POSITIVE (course to the right, clockwise
seen from above) during the first half-period; it is zero again at every ``t_start + k T / 2``.
Starting at a zero keeps the course command, and with it the bank command of
:func:`~sna.guidance.path_follower.bank_from_course`, continuous; :meth:`ScanWeave.stopped_at`
ends the weave at the next zero for the same reason. The offset is smooth (C-infinity) between
start and stop, so the bank command never jumps.

Defaults and their geometry (P 200 at 20 m/s, the 60 m corridor at 150-360 m ahead of
:mod:`sna.sensing.coverage`, the follower's bank limit 35 deg and course law of
:class:`~sna.guidance.FollowerParams`, the kinematic twin's 0.35 s bank lag). The commanded
amplitude ``A`` becomes a heading weave of ``a = G A`` (``G`` = :func:`weave_heading_gain`, see
"Realized heading amplitude" below); the geometry is about ``a``.

- Reach. The corridor's half-width 30 m is seen under ``atan(30 / 360) = 4.8 deg`` at the far
  end of the band and ``atan(30 / 150) = 11.3 deg`` at its near end. We ask for ``a = 7.5 deg``:
  the beam reaches the corridor edges from ``30 / tan 7.5 deg = 228 m`` out to the laser's
  360 m (the far 60 % of the band) and the central +-20 m strip from 150 m on.
- Sample spacing. The beam's peak angular rate is ``a 2 pi / T``; at the slowest laser rate
  (10 Hz) consecutive samples are ``a 2 pi / (T f)`` apart, which at 360 m must not exceed the
  4 m width of the thinnest obstacle we protect against (a 2 m-radius tree):
  ``a 2 pi / T <= 2 r f / R = 0.111 rad/s``. With ``a = 7.5 deg`` that is ``T >= 7.4 s``.
- Period ``T = 7.5 s``: the shortest round period allowed by the spacing rule. Shorter is
  better for an early first sighting (the sensor study: the chance that the first return comes
  at >= 300 m, Table 2's mildest category, is 0.6 at T = 10 s, 0.8 at 7.5 s and 0.9 at 5 s,
  where however the amplitude realized from 8 deg falls to 5 deg and the chance of any useful
  return to 0.97), and ``T <= 10.5 s``, the time the aircraft needs to close the band's 210 m
  at 20 m/s, makes the sweep cross every offset within its reach while an obstacle is in the
  band.
- Amplitude ``A = 8 deg`` commanded: ``G(7.5 s) = 0.94`` gives ``a = 7.5 deg``.
- Turn budget. The realized peak course rate ``a 2 pi / T = 6.3 deg/s`` needs a bank of
  ``atan(V a 2 pi / (T g)) = 12.6 deg``, about a third of the 35 deg limit (whose turn rate at
  20 m/s is ``g tan 35 deg / V = 19.7 deg/s``): the weave leaves most of the bank authority to
  path following and avoidance.
- Cost (small-angle, open loop, realized amplitude): cross-track excursion
  ``V a T / (2 pi) = 3.1 m`` peak, extra path length ``1 / J0(a) - 1 = 0.43 %``. The sensor
  study (``scenarios/studies/sensor_study.md``) measures both with the kinematic twin, and the
  detection probability the weave buys.
- Off by default (``enabled = False``): the ``paper_fig*`` scenarios follow their original path
  until they detect, as in the paper's Fig. 7.

Crosswind. The follower holds the path's COURSE; in a crosswind ``w`` the nose, and with it the
body-fixed beam, points ``asin(w / V)`` upwind of the path (5.7 deg at 2 m/s, 11.5 deg at
4 m/s, 17.5 deg at 6 m/s for 20 m/s), so a weave about the course sweeps a corridor shifted
upwind. :func:`crab_compensated` widens the weave by the crab angle so that the beam still
reaches the downwind side; the sensor study measures both (``## Crosswind``).

Realized heading amplitude: the offset is a command; the aircraft's heading follows it through
the follower's course law and vector field. Linearized about a straight path (course gain
``k_chi``, vector-field slope ``c = chi_inf (2/pi) k_e``, groundspeed ``V``, bank time constant
``tau``) the heading deviation answers the offset with::

    H(s) = k_chi s / (tau s^3 + s^2 + k_chi s + k_chi c V)

a band-pass (the vector field removes slow offsets, the course loop cannot follow fast ones)
with a mild resonance near ``sqrt(k_chi c V) = 0.46 rad/s`` (T = 14 s) for the defaults. Its gain
(:func:`weave_heading_gain`) is 0.64 at T = 5 s, 0.94 at 7.5 s, 1.10 at 10 s, 1.11 at 14 s,
0.93 at 20 s and 0.67 at 30 s; flown with the kinematic twin the heading amplitude matches it
within 1 % (tests/guidance/test_scan.py). On the 6-DOF model the designed course loop replaces
``k_chi`` and ``tau``: measure its realized amplitude there before relying on these numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sna.errors import InputError
from sna.guidance.path_follower import GRAVITY_MPS2, FollowerParams

__all__ = [
    "AMPLITUDE_MAX_RAD",
    "ScanConfigError",
    "ScanParams",
    "ScanWeave",
    "WeaveFlight",
    "crab_angle_rad",
    "crab_compensated",
    "extra_path_fraction",
    "lateral_excursion_m",
    "peak_bank_rad",
    "peak_course_rate_radps",
    "sample_spacing_rad",
    "scan_course_offset_rad",
    "weave_bank_demand_rad",
    "weave_heading_gain",
    "weave_unflyable",
]

AMPLITUDE_MAX_RAD = math.radians(30.0)
"""Largest weave amplitude accepted (twice Table 2's largest drift, 15 deg)."""


class ScanConfigError(InputError):
    """A scan parameter out of range; the message starts with the field name."""


@dataclass(frozen=True, slots=True)
class ScanParams:
    """The weave (radians, seconds; the scenario file says ``amplitude_deg``).

    - ``amplitude_rad``: peak course offset, in [0, 30 deg]; default 8 deg (module docstring).
    - ``period_s``: period of the weave, > 0; default 7.5 s (module docstring).
    - ``enabled``: the weave is flown at all; default False (the paper's figures fly without).
    """

    amplitude_rad: float = math.radians(8.0)
    period_s: float = 7.5
    enabled: bool = False

    def __post_init__(self) -> None:
        a = self.amplitude_rad
        if isinstance(a, bool) or not isinstance(a, int | float) or not math.isfinite(a):
            raise ScanConfigError(f"amplitude_rad: must be a finite number, got {a!r}")
        if not 0.0 <= a <= AMPLITUDE_MAX_RAD:
            raise ScanConfigError(
                f"amplitude_rad: must be within [0, {AMPLITUDE_MAX_RAD:.4f}] (0-30 deg), got {a:g}"
            )
        p = self.period_s
        if isinstance(p, bool) or not isinstance(p, int | float) or not math.isfinite(p):
            raise ScanConfigError(f"period_s: must be a finite number, got {p!r}")
        if p <= 0.0:
            raise ScanConfigError(f"period_s: must be > 0, got {p:g}")
        if not isinstance(self.enabled, bool):
            raise ScanConfigError(f"enabled: must be true or false, got {self.enabled!r}")
        object.__setattr__(self, "amplitude_rad", float(a))
        object.__setattr__(self, "period_s", float(p))

    @property
    def active(self) -> bool:
        """True when the weave turns the aircraft at all (enabled, non-zero amplitude)."""
        return self.enabled and self.amplitude_rad > 0.0

    @property
    def angular_frequency_radps(self) -> float:
        """``2 pi / period_s``."""
        return 2.0 * math.pi / self.period_s


def scan_course_offset_rad(t_s: float, params: ScanParams, start_s: float = 0.0) -> float:
    """The weave's course offset (rad, > 0 = to the right) at sim time ``t_s`` for a weave
    started at ``start_s``: ``A sin(2 pi (t - start) / T)``, 0 before ``start_s`` or when the
    weave is not :attr:`~ScanParams.active`. Pass it to ``PathFollower.step(...,
    course_offset_rad=...)``."""
    if not params.active or t_s < start_s:
        return 0.0
    return params.amplitude_rad * math.sin(params.angular_frequency_radps * (t_s - start_s))


@dataclass(frozen=True, slots=True)
class ScanWeave:
    """One weave as a value: its parameters, the sim time it started and the time it stops
    (``inf`` = runs on). :meth:`offset_rad` is the course offset; :meth:`stopped_at` asks it
    to end at the next zero of the offset, so the offset stays continuous."""

    params: ScanParams
    start_s: float = 0.0
    stop_s: float = math.inf
    roll_tau_s: float = 0.0
    """Time constant of the bank response the feed-forward of :meth:`terms` leads by."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.roll_tau_s) and 0.0 <= self.roll_tau_s < 5.0):
            raise ScanConfigError(f"roll_tau_s: must be in [0, 5) s, got {self.roll_tau_s!r}")
        if not math.isfinite(self.start_s):
            raise ScanConfigError(f"start_s: must be finite, got {self.start_s!r}")
        if math.isnan(self.stop_s) or self.stop_s < self.start_s:
            raise ScanConfigError(
                f"stop_s: must be >= start_s ({self.start_s:g}), got {self.stop_s!r}"
            )

    def offset_rad(self, t_s: float) -> float:
        """Course offset (rad, > 0 = right) at ``t_s``; 0 outside ``[start_s, stop_s)``."""
        if t_s >= self.stop_s:
            return 0.0
        return scan_course_offset_rad(t_s, self.params, self.start_s)

    def terms(
        self, t_s: float, airspeed_mps: float, groundspeed_mps: float
    ) -> tuple[float, float, float]:
        """What the follower needs to FLY the weave (issue 14, item 4), not only command it:
        ``(course_offset_rad, bank_ff_rad, cross_track_bias_m)``.

        - the course offset ``A sin(w t')`` (``t' = t - start_s``), as :meth:`offset_rad`;
        - a bank feed-forward that turns the nose at the offset's rate, ``atan(V_air A w
          cos(w t') / g)``, led by the roll response (``phi + tau phi'``, which cancels a
          first-order lag of ``roll_tau_s``): the course loop then only trims the residue,
          instead of chasing a command faster than its bandwidth;
        - the cross-track excursion the weave itself makes, ``V_g A cos(w t') / w`` (> 0 =
          left, zero mean), which the follower takes off the cross-track error of its vector
          field so that the field does not steer against the weave.

        The feed-forward and the bias fade in over the first period (smoothstep) so that the
        bank command starts continuous; zero outside ``[start_s, stop_s)``.
        """
        params = self.params
        if not params.active or t_s < self.start_s or t_s >= self.stop_s:
            return 0.0, 0.0, 0.0
        w = params.angular_frequency_radps
        a = params.amplitude_rad
        phase = w * (t_s - self.start_s)
        sin_p = math.sin(phase)
        cos_p = math.cos(phase)
        x = (t_s - self.start_s) / params.period_s
        fade = 1.0 if x >= 1.0 else x * x * (3.0 - 2.0 * x)
        turn = airspeed_mps * a * w / GRAVITY_MPS2  # tan(bank) at the peak course rate
        tan_bank = turn * cos_p
        d_tan_bank = -turn * w * sin_p
        bank = math.atan(tan_bank) + self.roll_tau_s * d_tan_bank / (1.0 + tan_bank * tan_bank)
        bias = groundspeed_mps * a * cos_p / w
        return a * sin_p, fade * bank, fade * bias

    def is_weaving(self, t_s: float) -> bool:
        """True while the weave turns the aircraft at ``t_s``."""
        return self.params.active and self.start_s <= t_s < self.stop_s

    def stopped_at(self, t_s: float) -> ScanWeave:
        """This weave ending at the first zero of its offset at or after ``t_s``
        (``start_s + k T / 2``); an earlier stop already set is kept."""
        half = 0.5 * self.params.period_s
        k = max(0, math.ceil((t_s - self.start_s) / half - 1e-9))
        stop = self.start_s + k * half
        return ScanWeave(self.params, self.start_s, min(stop, self.stop_s), self.roll_tau_s)


class WeaveFlight:
    """The weave as flown in the loop (issue 14, item 4): the three terms of
    :meth:`ScanWeave.terms` scaled by an amplitude gain ``g`` that keeps the REALIZED heading
    amplitude at the commanded one on whatever aircraft flies it.

    The feed-forward alone makes the twin fly its command within 3 %, but the P 200's roll
    loop peaks above 1 near the weave's frequency and its nose swings wider than its velocity,
    so the same command gives 1.27 times the amplitude on JSBSim. Each full period the heading
    deviation from the path course ``d(t)`` is demodulated against the weave (``a_s = 2 mean(d
    sin wt')``, ``a_c = 2 mean(d cos wt')``: the crab and slow path-following terms drop out),
    the loop's gain is ``G = hypot(a_s, a_c) / (mean(g) A)`` and ``g`` moves to ``1 / G``
    (clipped to ``[gain_min, gain_max]``) linearly over the next period, so every command stays
    continuous. The first period (the fade-in) is not measured. Mutable, one per run.
    """

    __slots__ = (
        "_from",
        "_k",
        "_n",
        "_sum_c",
        "_sum_g",
        "_sum_s",
        "_to",
        "gain_max",
        "gain_min",
        "offset_rad",
        "weave",
    )

    def __init__(self, weave: ScanWeave, gain_min: float = 0.5, gain_max: float = 2.0) -> None:
        if not 0.0 < gain_min <= 1.0 <= gain_max:
            raise ScanConfigError(f"gain_min, gain_max: need 0 < min <= 1 <= max, got {gain_min}")
        self.weave = weave
        self.gain_min = gain_min
        self.gain_max = gain_max
        self._k = -1
        self._from = self._to = 1.0
        self._n = 0
        self._sum_s = self._sum_c = self._sum_g = 0.0
        self.offset_rad = 0.0
        """The course offset of the last :meth:`terms` (for the log)."""

    def terms(
        self,
        t_s: float,
        airspeed_mps: float,
        groundspeed_mps: float,
        heading_rad: float,
        path_course_rad: float,
    ) -> tuple[float, float, float]:
        """``(course_offset_rad, bank_ff_rad, cross_track_bias_m)`` at ``t_s``, given the
        aircraft's heading and the path's course now (rad)."""
        weave = self.weave
        if not weave.is_weaving(t_s):
            self.offset_rad = 0.0
            return 0.0, 0.0, 0.0
        params = weave.params
        x = (t_s - weave.start_s) / params.period_s
        k = math.floor(x)
        if k != self._k:
            self._end_period()
            self._k = k
        g = self._from + (self._to - self._from) * (x - k)
        phase = params.angular_frequency_radps * (t_s - weave.start_s)
        d = math.remainder(heading_rad - path_course_rad, 2.0 * math.pi)
        self._n += 1
        self._sum_s += d * math.sin(phase)
        self._sum_c += d * math.cos(phase)
        self._sum_g += g
        offset, bank, bias = weave.terms(t_s, airspeed_mps, groundspeed_mps)
        self.offset_rad = g * offset
        return g * offset, g * bank, g * bias

    @property
    def gain(self) -> float:
        """The gain the current period ramps to."""
        return self._to

    def _end_period(self) -> None:
        n = self._n
        if self._k >= 1 and n > 0:
            realized = 2.0 * math.hypot(self._sum_s, self._sum_c) / n
            loop = realized / (self._sum_g / n * self.weave.params.amplitude_rad)
            # half a step toward 1 / G (a full step over-corrects: the heading answers a change
            # of g with the loop's own lag, so a period measures partly the older gain)
            target = self.gain_max if loop <= 0.0 else self._to * (1.0 / (loop * self._to)) ** 0.5
            self._from = self._to
            self._to = min(max(target, self.gain_min), self.gain_max)
        else:
            self._from = self._to
        self._n = 0
        self._sum_s = self._sum_c = self._sum_g = 0.0


def crab_angle_rad(heading_rad: float, course_rad: float) -> float:
    """Heading minus course over ground, wrapped to (-pi, pi] (rad; < 0 = nose left of the
    track, into a wind from the left)."""
    d = math.remainder(heading_rad - course_rad, 2.0 * math.pi)
    return math.pi if d == -math.pi else d


def crab_compensated(params: ScanParams, crab_rad: float) -> ScanParams:
    """``params`` with the amplitude widened by ``|crab_rad|`` (capped at
    :data:`AMPLITUDE_MAX_RAD`), period and ``enabled`` kept: the beam, which points ``crab``
    off the track, then still swings ``A`` past the track on the downwind side. Change a running
    weave's parameters only at a zero of its offset (:meth:`ScanWeave.stopped_at`, then a new
    :class:`ScanWeave` from that time) so the offset stays continuous. At the default period
    the wider weave breaks the 10 Hz spacing rule of the module docstring (fine at >= 50 Hz)."""
    if not math.isfinite(crab_rad):
        raise ScanConfigError(f"crab_rad: must be finite, got {crab_rad!r}")
    amp = min(params.amplitude_rad + abs(crab_rad), AMPLITUDE_MAX_RAD)
    return ScanParams(amp, params.period_s, params.enabled)


# ------------------------------------------------------------------------- geometry and cost


def peak_course_rate_radps(params: ScanParams) -> float:
    """Peak rate of the commanded course offset, ``A 2 pi / T`` (rad/s)."""
    return params.amplitude_rad * params.angular_frequency_radps


def peak_bank_rad(params: ScanParams, airspeed_mps: float) -> float:
    """Coordinated bank that turns at :func:`peak_course_rate_radps` at ``airspeed_mps``:
    ``atan(V A 2 pi / (T g))`` (the weave's steady bank demand, feed-forward free)."""
    return math.atan(airspeed_mps * peak_course_rate_radps(params) / GRAVITY_MPS2)


def weave_bank_demand_rad(params: ScanParams, airspeed_mps: float, roll_tau_s: float) -> float:
    """Peak bank command of the weave's feed-forward (:meth:`ScanWeave.terms`):
    ``atan(V A w / g)`` led by the roll response, ``|phi (1 + j w tau)|`` (rad)."""
    w = params.angular_frequency_radps
    return peak_bank_rad(params, airspeed_mps) * math.hypot(1.0, w * roll_tau_s)


def weave_unflyable(
    params: ScanParams, airspeed_mps: float, bank_limit_rad: float, roll_tau_s: float
) -> str | None:
    """Why the bank limit cannot fly this weave (``None`` when it can): its bank demand
    (:func:`weave_bank_demand_rad`) exceeds ``bank_limit_rad``. The message says what it would
    need: the longest amplitude or the shortest period the limit flies."""
    if not params.active:
        return None
    need = weave_bank_demand_rad(params, airspeed_mps, roll_tau_s)
    if need <= bank_limit_rad:
        return None
    # the amplitude scales tan(bank) linearly (the lead factor is fixed at this period)
    lead = math.hypot(1.0, params.angular_frequency_radps * roll_tau_s)
    tan_peak = math.tan(peak_bank_rad(params, airspeed_mps))
    max_amp_deg = math.degrees(params.amplitude_rad * math.tan(bank_limit_rad / lead) / tan_peak)
    # the shortest period: bisection on the demand (monotonic in the period)
    lo, hi = params.period_s, params.period_s * 1000.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        trial = ScanParams(params.amplitude_rad, mid, True)
        if weave_bank_demand_rad(trial, airspeed_mps, roll_tau_s) > bank_limit_rad:
            lo = mid
        else:
            hi = mid
    return (
        f"a +-{math.degrees(params.amplitude_rad):g} deg weave of period {params.period_s:g} s "
        f"needs {math.degrees(need):.1f} deg of bank at {airspeed_mps:g} m/s, over the bank "
        f"limit {math.degrees(bank_limit_rad):g} deg: lower amplitude_deg to "
        f"<= {math.floor(max_amp_deg * 10.0) / 10.0:g} or lengthen period_s to "
        f">= {math.ceil(hi * 10.0) / 10.0:g}"
    )


def sample_spacing_rad(params: ScanParams, rate_hz: float) -> float:
    """Largest beam angle between two consecutive laser samples, ``A 2 pi / (T f)`` (rad);
    times the range it is the widest gap the sweep leaves at that range."""
    return peak_course_rate_radps(params) / rate_hz


def lateral_excursion_m(params: ScanParams, groundspeed_mps: float) -> float:
    """Open-loop peak cross-track excursion of the weave, ``V A T / (2 pi)`` (small angles; the
    follower's vector field reduces it)."""
    return groundspeed_mps * params.amplitude_rad / params.angular_frequency_radps


def extra_path_fraction(params: ScanParams, heading_amplitude_rad: float | None = None) -> float:
    """Extra distance flown per distance made good for a sinusoidal heading weave of amplitude
    ``heading_amplitude_rad`` (default the commanded amplitude): ``1 / J0(A) - 1`` (J0 the
    Bessel function: the mean of ``cos(A sin wt)``)."""
    a = params.amplitude_rad if heading_amplitude_rad is None else heading_amplitude_rad
    # J0 by its power series: |a| <= 30 deg needs a few terms for double precision
    x2 = 0.25 * a * a
    term, j0 = 1.0, 1.0
    for k in range(1, 12):
        term *= -x2 / (k * k)
        j0 += term
    return 1.0 / j0 - 1.0


def weave_heading_gain(
    params: ScanParams,
    follower: FollowerParams | None = None,
    groundspeed_mps: float = 20.0,
    bank_tau_s: float = 0.35,
) -> float:
    """Linear gain |H(j 2 pi / T)| from the course offset to the heading deviation on a straight
    path: ``H(s) = k_chi s / (tau s^3 + s^2 + k_chi s + k_chi c V)`` with ``c = chi_inf (2/pi)
    k_e`` the slope of the follower's vector field (module docstring). ``bank_tau_s`` is the
    bank response's time constant (the kinematic twin's 0.35 s by default)."""
    f = FollowerParams() if follower is None else follower
    k = f.course_gain_1ps
    c = f.course_inf_rad * (2.0 / math.pi) * f.cross_track_gain_1pm
    w = params.angular_frequency_radps
    s = 1j * w
    h = k * s / (bank_tau_s * s**3 + s**2 + k * s + k * c * groundspeed_mps)
    return abs(h)
