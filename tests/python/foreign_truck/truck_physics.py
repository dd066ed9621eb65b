"""The physics of a two-axle heavy truck: 7 degrees of freedom, standard library only.

This is "a vehicle no one here designed for our interface": its own frame, its own
corner order, its own parameter values, its own road. Two FMU front-ends wrap it
(``foreign_truck.py``: the truck's own interface; ``interface_truck.py``: ours); the
physics is here once, so the two can only differ by what their interfaces do.

Frame (SAE J670, as many vehicle-dynamics tools use): x forward, y right, z DOWN.
Pitch is positive nose up, roll positive right side down. All quantities here are SI
(m, rad, N, kg, s); the front-ends convert. Corners are in the order FL, FR, RL, RR.

States are deviations from the static equilibrium of the unladen truck (body and
wheels at rest, strut preloads carrying the body, tyre preloads carrying body and
wheels): ``z, theta, phi`` (body heave at the CG, pitch, roll), ``zw[c]`` (wheel
heave), and their rates.

Per corner c at (x_c, y_c) from the CG:
  body point     z_c  = z - x_c theta + y_c phi
  compression    s_c  = z_c - zw_c                   (strut shorter than at rest: > 0)
  strut force    F_c  = k_c s_c (1 + eps s_c^2) + c_c v_c + d_c v_c |v_c|
                 (pushes body up and wheel down when compressed; v_c = ds_c/dt)
  actuator       A_c  (tension positive: pulls body down to the wheel)
  tyre           T_c  = max(0, T0_c + kt_c (zw_c - r_c) + ct_c (vw_c - rv_c))
                 (total vertical load, lift-off when it would pull; r_c the road
                 surface, z down, so a bump is negative)
  body           M z''       = sum(A_c - F_c) + m_p g
                 Iy' theta'' = sum(x_c (F_c - A_c)) - x_p m_p g
                 Ix' phi''   = sum(y_c (A_c - F_c)) + y_p m_p g
  wheel          mw_c zw_c'' = F_c - A_c - (T_c - T0_c)
with M = m + m_p, and the payload m_p (at x_p, y_p) acting from t_p on as a step
(sampled at the start of each internal step); Iy' = Iy (1 + m_p/m), Ix' likewise: the
cargo is spread like the body, its offset acts through its weight.

The strut preloads P_c carry the body weight with no pitch and roll moment; with four
corners that is one equation short, closed by the stiffness: P = W A^T (A W A^T)^-1 b,
W the corners' spring-and-tyre series stiffness (what a body lowered level onto its
springs would settle to). Static tyre loads T0_c = P_c + mw_c g.

Integration: classic RK4 with ``substeps`` equal internal steps per communication step,
the actuator forces held over the step.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field, replace

G = 9.80665
CORNERS = ("FL", "FR", "RL", "RR")
LEFT = (True, False, True, False)
FRONT = (True, True, False, False)

# Road modes, the truck's own numbering.
ROAD_FLAT, ROAD_RANDOM, ROAD_BUMP = 1, 2, 3
# Bump tracks, the truck's own numbering.
TRACK_LEFT, TRACK_RIGHT, TRACK_BOTH = 1, 2, 3

#: number of sines per wheel track of the random road
ROAD_SINES = 20
#: spatial band of the random road, 1/m (wavelengths 40 m .. 0.4 m)
ROAD_BAND = (0.025, 2.5)
#: the random road fades in over its first metres, so that no wheel starts on a step
ROAD_FADE_IN = 4.0


@dataclass
class TruckParams:
    """The truck's parameters, SI, SAE frame, corners FL, FR, RL, RR."""

    mass: float = 21500.0  # sprung mass, unladen, kg
    iy: float = 1.25e5  # pitch inertia, kg.m2
    ix: float = 2.2e4  # roll inertia, kg.m2
    x: tuple = (3.05, 3.05, -1.85, -1.85)  # corner x from the CG, forward, m
    y: tuple = (-1.03, 1.03, -0.93, 0.93)  # corner y from the CG, right, m
    k: tuple = (3.8e5, 3.8e5, 6.2e5, 6.2e5)  # strut spring, N/m
    eps: tuple = (35.0, 35.0, 35.0, 35.0)  # cubic spring term, 1/m2
    c: tuple = (2.0e4, 2.0e4, 2.8e4, 2.8e4)  # linear damping, N.s/m
    d: tuple = (6.0e3, 6.0e3, 8.0e3, 8.0e3)  # quadratic damping, N.s2/m2
    mw: tuple = (520.0, 520.0, 1150.0, 1150.0)  # unsprung mass, kg
    kt: tuple = (1.05e6, 1.05e6, 2.3e6, 2.3e6)  # tyre stiffness, N/m
    ct: tuple = (900.0, 900.0, 2000.0, 2000.0)  # tyre damping, N.s/m
    travel_limit: float = 0.11  # strut travel to the bump stop, m (reporting only)
    payload: float = 6000.0  # kg
    payload_time: float = 0.5  # s
    payload_x: float = 0.0  # m, forward of the CG
    payload_y: float = 0.0  # m, right of the CG
    speed: float = 25.0 / 3.6  # m/s
    road_mode: int = ROAD_RANDOM
    road_seed: int = 7
    road_gq: float = 1024e-6  # Gq(n0), m3
    road_n0: float = 0.1  # 1/m
    road_nc: float = 0.011  # 1/m
    road_coherence: float = 0.6  # left/right correlation of every road band
    road_psd_scale: float = 1.0  # multiplies the spectrum Gq n0^2 / (n^2 + nc^2)
    bump_distance: float = 10.0  # front axle travel to the start of the bump, m
    bump_length: float = 2.0  # m
    bump_height: float = 0.04  # m, up positive (negative: a pothole)
    bump_track: int = TRACK_BOTH
    substeps: int = 2


class TruckError(ValueError):
    """A parameter the truck cannot run with: names the parameter and its value."""


def _check(p: TruckParams) -> None:
    positive = {"mass": p.mass, "iy": p.iy, "ix": p.ix}
    for i, c in enumerate(CORNERS):
        positive.update({f"k[{c}]": p.k[i], f"mw[{c}]": p.mw[i], f"kt[{c}]": p.kt[i]})
    for name, value in positive.items():
        if not (math.isfinite(value) and value > 0):
            raise TruckError(f"{name} = {value!r} must be finite and positive")
    for name in ("payload", "speed", "road_gq", "road_n0", "road_nc", "road_psd_scale", "bump_length"):
        value = getattr(p, name)
        if not (math.isfinite(value) and value >= 0):
            raise TruckError(f"{name} = {value!r} must be finite and not negative")
    if not -1.0 <= p.road_coherence <= 1.0:
        raise TruckError(f"road_coherence = {p.road_coherence!r} must lie in [-1, 1]")
    if p.road_mode not in (ROAD_FLAT, ROAD_RANDOM, ROAD_BUMP):
        raise TruckError(f"road_mode = {p.road_mode!r}: 1 flat, 2 random, 3 bump")
    if p.bump_track not in (TRACK_LEFT, TRACK_RIGHT, TRACK_BOTH):
        raise TruckError(f"bump_track = {p.bump_track!r}: 1 left, 2 right, 3 both")
    if not 1 <= p.substeps <= 1000:
        raise TruckError(f"substeps = {p.substeps!r} must lie in 1..1000")
    if p.road_mode == ROAD_BUMP and p.bump_length <= 0:
        raise TruckError(f"bump_length = {p.bump_length!r} must be positive for a bump")
    if min(wheelbases(p)[2:]) <= 0:
        raise TruckError(f"x = {p.x!r}: the front corners must lie ahead of the rear ones")


def wheelbases(p: TruckParams) -> tuple:
    """Distance from the front to the rear wheel of each corner's side, m."""
    left = p.x[0] - p.x[2]
    right = p.x[1] - p.x[3]
    return (0.0, 0.0, left, right)


def _solve3(a, b):
    """Solve the 3x3 system a x = b (Cramer's rule: only at start, on a well-posed matrix)."""
    def det(m):
        return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))

    d = det(a)
    if d == 0 or not math.isfinite(d):
        raise TruckError("the corner layout carries no pitch or roll moment (corners on a line)")
    out = []
    for col in range(3):
        m = [list(row) for row in a]
        for row in range(3):
            m[row][col] = b[row]
        out.append(det(m) / d)
    return out


def strut_preloads(p: TruckParams) -> list:
    """Static strut forces P_c (N) carrying the unladen body level."""
    w = [p.k[i] * p.kt[i] / (p.k[i] + p.kt[i]) for i in range(4)]
    rows = ([1.0] * 4, list(p.x), list(p.y))
    awa = [[sum(rows[r][i] * w[i] * rows[s][i] for i in range(4)) for s in range(3)] for r in range(3)]
    lam = _solve3(awa, [p.mass * G, 0.0, 0.0])
    return [w[i] * sum(rows[r][i] * lam[r] for r in range(3)) for i in range(4)]


def static_tyre_loads(p: TruckParams) -> list:
    """Static tyre loads T0_c (N) of the unladen truck."""
    return [f + p.mw[i] * G for i, f in enumerate(strut_preloads(p))]


class Road:
    """The road surface under each wheel as a function of time, z down (m, m/s)."""

    def __init__(self, p: TruckParams):
        self.mode = p.road_mode
        self.speed = p.speed
        self.delay = wheelbases(p)  # distance behind the front axle of the same side
        if self.mode == ROAD_RANDOM:
            self._random(p)
        elif self.mode == ROAD_BUMP:
            self.start, self.length, self.height = p.bump_distance, p.bump_length, p.bump_height
            on_left = p.bump_track in (TRACK_LEFT, TRACK_BOTH)
            on_right = p.bump_track in (TRACK_RIGHT, TRACK_BOTH)
            self.on = tuple(on_left if LEFT[i] else on_right for i in range(4))

    def _random(self, p: TruckParams) -> None:
        """Sum of sines per track: log-spaced bands of the spectrum
        Gd(n) = scale Gq n0^2 / (n^2 + nc^2), amplitude sqrt(2 Gd dn), seeded phases; the
        right track's phase in each band differs from the left's by +-acos(coherence),
        so the two tracks have equal spectra and correlation = coherence in every band."""
        rng = random.Random(p.road_seed)
        lo, hi = ROAD_BAND
        ratio = (hi / lo) ** (1.0 / ROAD_SINES)
        shift = math.acos(p.road_coherence)
        left, right = [], []
        for k in range(ROAD_SINES):
            a, b = lo * ratio ** k, lo * ratio ** (k + 1)
            n = math.sqrt(a * b)
            psd = p.road_psd_scale * p.road_gq * p.road_n0 ** 2 / (n * n + p.road_nc ** 2)
            amplitude = math.sqrt(2.0 * psd * (b - a))
            omega = 2.0 * math.pi * n
            phase = 2.0 * math.pi * rng.random()
            sign = 1.0 if rng.random() < 0.5 else -1.0
            left.append((omega, amplitude, phase))
            right.append((omega, amplitude, phase + sign * shift))
        self.tracks = tuple(left if LEFT[i] else right for i in range(4))

    def at(self, t: float):
        """([r_c], [rv_c]): road surface (z down) and its rate under FL, FR, RL, RR."""
        mode = self.mode
        if mode == ROAD_FLAT:
            return [0.0] * 4, [0.0] * 4
        v = self.speed
        front = v * t
        z, vz = [0.0] * 4, [0.0] * 4
        if mode == ROAD_RANDOM:
            fade = ROAD_FADE_IN
            for i in range(4):
                s = front - self.delay[i]
                if s <= 0.0:
                    continue
                sin, cos = math.sin, math.cos
                h = dh = 0.0
                for omega, amplitude, phase in self.tracks[i]:
                    arg = omega * s + phase
                    h += amplitude * sin(arg)
                    dh += amplitude * omega * cos(arg)
                if s < fade:
                    w = 0.5 - 0.5 * cos(math.pi * s / fade)
                    dw = 0.5 * math.pi / fade * sin(math.pi * s / fade)
                    h, dh = w * h, dw * h + w * dh
                # elevation up -> surface z down
                z[i] = -h
                vz[i] = -v * dh
            return z, vz
        start, length, height = self.start, self.length, self.height
        for i in range(4):
            s = front - self.delay[i] - start
            if self.on[i] and 0.0 < s < length:
                arg = math.pi * s / length
                z[i] = -height * math.sin(arg)
                vz[i] = -height * math.pi / length * v * math.cos(arg)
        return z, vz


@dataclass
class TruckOutputs:
    """Everything a front-end reports, SI, SAE frame, corners FL, FR, RL, RR."""

    z: float = 0.0
    vz: float = 0.0
    az: float = 0.0
    theta: float = 0.0
    vtheta: float = 0.0
    atheta: float = 0.0
    phi: float = 0.0
    vphi: float = 0.0
    aphi: float = 0.0
    compression: list = field(default_factory=lambda: [0.0] * 4)
    compression_rate: list = field(default_factory=lambda: [0.0] * 4)
    strut_force: list = field(default_factory=lambda: [0.0] * 4)  # passive, dynamic part
    wheel_z: list = field(default_factory=lambda: [0.0] * 4)
    tyre_load: list = field(default_factory=lambda: [0.0] * 4)  # total
    road_z: list = field(default_factory=lambda: [0.0] * 4)


class Truck:
    """The running truck: parameters fixed at construction, state advanced by step()."""

    def __init__(self, p: TruckParams):
        _check(p)
        self.p = replace(p)
        self.preload = strut_preloads(p)
        self.t0 = [f + p.mw[i] * G for i, f in enumerate(self.preload)]
        self.road = Road(p)
        self.state = [0.0] * 14
        self.time = 0.0
        self.actuator = [0.0] * 4
        self.outputs = TruckOutputs()
        self._road_end_time, self._road_end = None, None
        self._update_outputs(self.time)

    def payload_at(self, t: float) -> float:
        return self.p.payload if t >= self.p.payload_time else 0.0

    def _derivatives(self, s, r, rv, actuator, payload):
        """d/dt of the 14 states, plus the per-corner strut compression, rate, passive
        force and tyre load (for the outputs)."""
        p = self.p
        z, th, ph = s[0], s[1], s[2]
        vz, vth, vph = s[7], s[8], s[9]
        x, y, k, eps, c, d = p.x, p.y, p.k, p.eps, p.c, p.d
        kt, ct, mw, t0 = p.kt, p.ct, p.mw, self.t0
        fz = fth = fph = 0.0
        dwheel = [0.0] * 4
        comp, rate, force, load = [0.0] * 4, [0.0] * 4, [0.0] * 4, [0.0] * 4
        for i in range(4):
            xi, yi = x[i], y[i]
            zw, vw = s[3 + i], s[10 + i]
            sc = z - xi * th + yi * ph - zw
            vc = vz - xi * vth + yi * vph - vw
            f = k[i] * sc * (1.0 + eps[i] * sc * sc) + c[i] * vc + d[i] * vc * abs(vc)
            a = actuator[i]
            tyre = t0[i] + kt[i] * (zw - r[i]) + ct[i] * (vw - rv[i])
            if tyre < 0.0:
                tyre = 0.0
            net = a - f  # on the body, z down
            fz += net
            fth -= xi * net
            fph += yi * net
            dwheel[i] = (f - a - (tyre - t0[i])) / mw[i]
            comp[i], rate[i], force[i], load[i] = sc, vc, f, tyre
        weight = payload * G
        scale = 1.0 + payload / p.mass
        az = (fz + weight) / (p.mass + payload)
        ath = (fth - p.payload_x * weight) / (p.iy * scale)
        aph = (fph + p.payload_y * weight) / (p.ix * scale)
        ds = [vz, vth, vph, s[10], s[11], s[12], s[13], az, ath, aph] + dwheel
        return ds, comp, rate, force, load

    def step(self, t: float, h: float, actuator) -> None:
        """Advance from t to t + h with the actuator forces (N, tension positive) held."""
        if not (math.isfinite(h) and h > 0):
            raise TruckError(f"step size {h!r} must be finite and positive")
        self.actuator = [float(a) for a in actuator]
        for a in self.actuator:
            if not math.isfinite(a):
                raise TruckError(f"actuator force {a!r} is not finite")
        n = self.p.substeps
        dt = h / n
        road = self.road.at
        s = self.state
        deriv = self._derivatives
        act = self.actuator
        # The road at the end of the last step, if the master's t is that same time.
        r0, rv0 = self._road_end if self._road_end_time == t else road(t)
        for j in range(n):
            tj = t + j * dt
            payload = self.payload_at(tj)
            rm, rvm = road(tj + 0.5 * dt)
            r1, rv1 = road(t + (j + 1) * dt) if j + 1 < n else road(t + h)
            k1 = deriv(s, r0, rv0, act, payload)[0]
            s2 = [a + 0.5 * dt * b for a, b in zip(s, k1)]
            k2 = deriv(s2, rm, rvm, act, payload)[0]
            s3 = [a + 0.5 * dt * b for a, b in zip(s, k2)]
            k3 = deriv(s3, rm, rvm, act, payload)[0]
            s4 = [a + dt * b for a, b in zip(s, k3)]
            k4 = deriv(s4, r1, rv1, act, payload)[0]
            s = [a + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
            r0, rv0 = r1, rv1
        for v in s:
            if not math.isfinite(v):
                raise TruckError(f"the state is no longer finite at t = {t + h!r} (step {h!r})")
        self.state = s
        self.time = t + h
        self._road_end_time, self._road_end = self.time, (r0, rv0)
        self._update_outputs(self.time, r0, rv0)

    def _update_outputs(self, t: float, r=None, rv=None) -> None:
        s = self.state
        if r is None:
            r, rv = self.road.at(t)
        ds, comp, rate, force, load = self._derivatives(s, r, rv, self.actuator, self.payload_at(t))
        o = self.outputs
        o.z, o.theta, o.phi = s[0], s[1], s[2]
        o.vz, o.vtheta, o.vphi = s[7], s[8], s[9]
        o.az, o.atheta, o.aphi = ds[7], ds[8], ds[9]
        o.compression, o.compression_rate, o.strut_force = comp, rate, force
        o.wheel_z = s[3:7]
        o.tyre_load = load
        o.road_z = r
