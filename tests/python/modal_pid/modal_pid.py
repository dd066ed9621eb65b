"""A modal PID suspension controller as an FMI 2.0 Co-Simulation FMU, built with PythonFMU.

The second controller from another toolchain that the scenario suite runs (the first is
the skyhook of ``tests/python/skyhook``), written to the interface contract of
``shared/spec/interface.md`` and tuned by rule of thumb, not against our plant's results.

It reads ``body.vz``, ``body.pitchRate``, ``body.rollRate`` and the four
``suspension[i].deflection`` and writes ``actuator[i].force`` (N, positive pushes the body
up), station i = 1 front-right, 2 front-left, 3 rear-right, 4 rear-left.

Per channel c of heave, pitch and roll, a PID on the body's position relative to the
wheels (what a levelling system measures) with the damping on the absolute body rate
(the skyhook idea):

    U_c = -(kp_c e_c + ki_c integral(e_c) + kd_c rate_c)

where e = [heave, pitch, roll] relative to the wheels is the least-squares fit of the
deflections, dy_i = e_heave - lx_i e_pitch + ly_i e_roll, and rate = [vz, pitchRate,
rollRate]. The generalized command U = [Fz, My, Mx] is allocated to the four actuators
as the minimum-norm F with sum F_i = Fz, sum -lx_i F_i = My, sum ly_i F_i = Mx, then each
force is clipped to the actuator rating. The integrators hold while any force is clipped
(conditional anti-windup).

Gains, from the passive suspension of parameters.md (heave stiffness 2.1e6 N/m, pitch
1.19e7 N.m/rad, roll 2.1e6 N.m/rad; body modes near 9 rad/s): kd adds about 0.3 of
critical damping to each body mode, ki levels a static offset in about 1 s (ki = the
passive stiffness per second), and kp is 5 % of the passive stiffness so as not to
stiffen the ride.

Sampled like the skyhook: the forces are computed in doStep from the inputs at the
start of the step and held over the next one, so ``dependencies=""``. The integrators
are stepped by forward Euler over the communication step.
Build: ``fmu_helpers.build_pythonfmu`` (``python -m pythonfmu build -f modal_pid.py
../pythonfmu_support.py -d <dir>`` with ``..`` on PYTHONPATH) writes ``ModalPid.fmu``.
"""

from pythonfmu import Fmi2Causality, Fmi2Variability
from pythonfmu_support import InterfaceController, si_units

STATIONS = (1, 2, 3, 4)
CHANNELS = ("heave", "pitch", "roll")
LX = (2.8, 2.8, -2.0, -2.0)
LY = (-1.0, 1.0, -1.0, 1.0)
RATING = 80e3
GAIN_NAMES = {"kp": "Proportional", "ki": "Integral", "kd": "Rate"}
RATES = {"heave": "body.vz", "pitch": "body.pitchRate", "roll": "body.rollRate"}
# channel -> (kp, ki, kd) and their units
GAINS = {"heave": (1.05e5, 2.1e6, 1.35e5), "pitch": (5.9e5, 1.19e7, 8.0e5), "roll": (1.05e5, 2.1e6, 1.35e5)}
GAIN_UNITS = {"heave": ("N/m", "N/(m.s)", "N.s/m"), "pitch": ("N.m/rad", "N.m/(rad.s)", "N.m.s/rad"),
              "roll": ("N.m/rad", "N.m/(rad.s)", "N.m.s/rad")}


def inverse3(a):
    """Inverse of a 3 x 3 matrix (lists), by the adjugate."""
    (p, q, r), (s, t, u), (v, w, x) = a
    det = p * (t * x - u * w) - q * (s * x - u * v) + r * (s * w - t * v)
    if det == 0:
        raise ValueError("the station geometry is singular (collinear stations)")
    adj = [[t * x - u * w, r * w - q * x, q * u - r * t],
           [u * v - s * x, p * x - r * v, r * s - p * u],
           [s * w - t * v, q * v - p * w, p * t - q * s]]
    return [[adj[i][j] / det for j in range(3)] for i in range(3)]


class ModalPid(InterfaceController):
    author = "CFABC reference implementation contributors"
    description = ("Modal PID for the HeavyVehicle7Dof plant: PI on heave, pitch and roll relative to the "
                   "wheels, damping on the absolute body rates, minimum-norm allocation, clipped to the rating")
    UNITS = si_units("N", "m", "m/s", "rad/s", "N/m", "N/(m.s)", "N.s/m", "N.m/rad", "N.m/(rad.s)", "N.m.s/rad")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.integral = {c: 0.0 for c in CHANNELS}
        self.add_body_rates()
        for i in STATIONS:
            self.add(f"suspension[{i}].deflection", "m", Fmi2Causality.input, Fmi2Variability.continuous, 0.0,
                     f"Measured suspension deflection at station {i}, extension positive")
        self.add_forces(STATIONS)
        for c in CHANNELS:
            for what, gain, unit in zip(("kp", "ki", "kd"), GAINS[c], GAIN_UNITS[c]):
                self.add(f"pid.{c}.{what}", unit, Fmi2Causality.parameter, Fmi2Variability.fixed, gain,
                         f"{GAIN_NAMES[what]} gain, {c} channel")
        self.add_rating_and_geometry(RATING, LX, LY)
        self.geometry()

    def geometry(self):
        """A (4 x 3, rows [1, -lx_i, ly_i]) and inv(A^T A), from the current parameters."""
        v = self.values
        self.rows = [(1.0, -v[f"nominal.lx[{i}]"], v[f"nominal.ly[{i}]"]) for i in STATIONS]
        ata = [[sum(r[a] * r[b] for r in self.rows) for b in range(3)] for a in range(3)]
        self.inv_ata = inverse3(ata)

    def relative_position(self):
        """[heave, pitch, roll] of the body relative to the wheels, least squares from the deflections."""
        dy = [self.values[f"suspension[{i}].deflection"] for i in STATIONS]
        atb = [sum(r[a] * d for r, d in zip(self.rows, dy)) for a in range(3)]
        return [sum(self.inv_ata[a][b] * atb[b] for b in range(3)) for a in range(3)]

    def forces(self, position):
        v = self.values
        u = [-(v[f"pid.{c}.kp"] * e + v[f"pid.{c}.ki"] * self.integral[c] + v[f"pid.{c}.kd"] * v[RATES[c]])
             for c, e in zip(CHANNELS, position)]
        weights = [sum(self.inv_ata[a][b] * u[b] for b in range(3)) for a in range(3)]
        raw = [sum(r[a] * weights[a] for a in range(3)) for r in self.rows]
        rating = v["actuator.rating"]
        if rating <= 0:
            return raw, False
        clipped = [max(-rating, min(rating, f)) for f in raw]
        return clipped, clipped != raw

    def exit_initialization_mode(self):
        self.geometry()
        self.integral = {c: 0.0 for c in CHANNELS}
        self.update(0.0)

    def update(self, step_size: float):
        position = self.relative_position()
        forces, saturated = self.forces(position)
        for i, f in zip(STATIONS, forces):
            self.values[f"actuator[{i}].force"] = f
        if not saturated:
            for c, e in zip(CHANNELS, position):
                self.integral[c] += e * step_size

    def do_step(self, current_time: float, step_size: float) -> bool:
        self.update(step_size)
        return True
