"""ForeignTruck: the truck of ``truck_physics.py`` behind an interface of its own, as an FMI
2.0 Co-Simulation FMU built with PythonFMU.

Nothing here follows ``shared/spec/interface.md``: this is how a third-party tool might
export its truck. SAE frame (x forward, y right, z DOWN; pitch positive nose up, roll
positive right side down), corners FL, FR, RL, RR, lengths in mm, angles in deg,
forces in kN, accelerations in g, speed in km/h, the payload as a mass in kg, the strut
travel positive in compression, the actuator force positive in tension (pulling the
body down to the wheel), the tyre load as the total vertical load, and a road mode
numbered 1 flat, 2 random, 3 bump.

Build: ``build.build_fmu("ForeignTruck", dest)`` (``python -m pythonfmu build -f foreign_truck.py
truck_physics.py fmu_support.py ../pythonfmu_support.py`` with ``..`` on PYTHONPATH)
writes ``ForeignTruck.fmu``.
"""

from __future__ import annotations

from pythonfmu import Fmi2Causality
from pythonfmu.default_experiment import DefaultExperiment

from fmu_support import DEG, TruckSlave
from truck_physics import CORNERS, G

MM = 1e-3
KN = 1e3

UNITS = {
    "mm": ({"m": 1}, 1e-3),
    "mm/s": ({"m": 1, "s": -1}, 1e-3),
    "g": ({"m": 1, "s": -2}, G),
    "deg": ({"rad": 1}, DEG),
    "deg/s": ({"rad": 1, "s": -1}, DEG),
    "deg/s2": ({"rad": 1, "s": -2}, DEG),
    "kN": ({"kg": 1, "m": 1, "s": -2}, 1e3),
    "kg": ({"kg": 1}, 1.0),
    "kg.m2": ({"kg": 1, "m": 2}, 1.0),
    "s": ({"s": 1}, 1.0),
    "m": ({"m": 1}, 1.0),
    "km/h": ({"m": 1, "s": -1}, 1.0 / 3.6),
    "cm3": ({"m": 3}, 1e-6),
    "1/km": ({"m": -1}, 1e-3),
}


class ForeignTruck(TruckSlave):
    author = "CFABC reference implementation contributors (a test vehicle)"
    description = ("Two-axle heavy truck, 7 DOF, SAE frame (z down), corners FL FR RL RR, "
                   "mm / deg / kN / g; built-in random or bump road")
    UNITS = UNITS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=5.0, step_size=1e-3)
        out = lambda: self.truck.outputs  # noqa: E731

        # ------------------------------------------------------------ inputs
        for i, c in enumerate(CORNERS):
            self.add_input(f"Strut.{c}.Force", "kN", i, KN,
                           f"Actuator force in the {c} strut, tension positive (pulls the body down to the wheel)")

        # ------------------------------------------------------------ outputs
        self.add_output("Chassis.Heave", "mm", lambda: out().z / MM,
                        "Body heave at the CG from the unladen static position, down positive")
        self.add_output("Chassis.HeaveVel", "mm/s", lambda: out().vz / MM, "Body heave velocity, down positive")
        self.add_output("Chassis.HeaveAcc", "g", lambda: out().az / G, "Body heave acceleration, down positive")
        self.add_output("Chassis.Pitch", "deg", lambda: out().theta / DEG, "Body pitch, nose up positive")
        self.add_output("Chassis.PitchVel", "deg/s", lambda: out().vtheta / DEG, "Body pitch rate, nose up positive")
        self.add_output("Chassis.PitchAcc", "deg/s2", lambda: out().atheta / DEG,
                        "Body pitch acceleration, nose up positive")
        self.add_output("Chassis.Roll", "deg", lambda: out().phi / DEG, "Body roll, right side down positive")
        self.add_output("Chassis.RollVel", "deg/s", lambda: out().vphi / DEG, "Body roll rate, right side down positive")
        self.add_output("Chassis.RollAcc", "deg/s2", lambda: out().aphi / DEG,
                        "Body roll acceleration, right side down positive")
        for i, c in enumerate(CORNERS):
            self.add_output(f"Strut.{c}.Travel", "mm", lambda i=i: out().compression[i] / MM,
                            f"{c} strut travel from its static length, compression positive")
            self.add_output(f"Strut.{c}.TravelVel", "mm/s", lambda i=i: out().compression_rate[i] / MM,
                            f"{c} strut travel rate, compression positive")
            self.add_output(f"Tyre.{c}.Fz", "kN", lambda i=i: out().tyre_load[i] / KN,
                            f"{c} tyre vertical load (total, 0 when the wheel lifts off)")
            self.add_output(f"Wheel.{c}.Heave", "mm", lambda i=i: out().wheel_z[i] / MM,
                            f"{c} wheel heave from its static position, down positive")
            self.add_output(f"Road.{c}.Z", "mm", lambda i=i: out().road_z[i] / MM,
                            f"Road surface under the {c} wheel, down positive")
        for i, c in enumerate(CORNERS):
            self.add_real(f"Tyre.{c}.StaticFz", "kN", Fmi2Causality.calculatedParameter,
                          lambda i=i: self.truck.t0[i] / KN, None,
                          f"{c} tyre static load of the unladen truck")

        # ------------------------------------------------------------ parameters
        p = self.add_parameter
        p("Chassis.Mass", "kg", "mass", 1.0, "Sprung mass of the unladen truck")
        p("Chassis.InertiaPitch", "kg.m2", "iy", 1.0, "Pitch inertia of the unladen sprung mass")
        p("Chassis.InertiaRoll", "kg.m2", "ix", 1.0, "Roll inertia of the unladen sprung mass")
        for i, c in enumerate(CORNERS):
            p(f"Corner.{c}.PosX", "mm", "x", MM, f"{c} strut x from the CG, forward positive", index=i)
            p(f"Corner.{c}.PosY", "mm", "y", MM, f"{c} strut y from the CG, right positive", index=i)
        p("Strut.MaxTravel", "mm", "travel_limit", MM, "Strut travel to the bump stop (for reports)")
        p("Payload.Mass", "kg", "payload", 1.0,
          "Payload on the body (its inertia scales the body's; its offset acts through its weight)")
        p("Payload.Time", "s", "payload_time", 1.0, "Time at which the payload is set down")
        p("Payload.PosX", "mm", "payload_x", MM, "Payload x from the CG, forward positive")
        p("Payload.PosY", "mm", "payload_y", MM, "Payload y from the CG, right positive")
        p("Vehicle.Speed", "km/h", "speed", 1.0 / 3.6, "Forward speed")
        self.add_integer_parameter("Road.Mode", "road_mode", 1, 3,
                                   "Road: 1 = flat, 2 = random (sum of sines), 3 = half-sine bump")
        self.add_integer_parameter("Road.Seed", "road_seed", None, None,
                                   "Seed of the random road: the same seed gives the same road")
        p("Road.Roughness", "cm3", "road_gq", 1e-6, "Random road: displacement PSD at the reference wavenumber")
        p("Road.RefWavenumber", "1/km", "road_n0", 1e-3, "Random road: reference wavenumber")
        p("Road.CutoffWavenumber", "1/km", "road_nc", 1e-3, "Random road: low wavenumber cut-off")
        p("Road.Coherence", None, "road_coherence", 1.0, "Random road: left/right correlation in every band")
        p("Road.PSDScale", None, "road_psd_scale", 1.0, "Random road: factor on the PSD")
        p("Road.Bump.Distance", "m", "bump_distance", 1.0, "Bump road: front axle travel to the start of the bump")
        p("Road.Bump.Length", "mm", "bump_length", MM, "Bump road: length of the half sine")
        p("Road.Bump.Height", "mm", "bump_height", MM, "Bump road: height of the half sine (negative: a pothole)")
        self.add_integer_parameter("Road.Bump.Track", "bump_track", 1, 3,
                                   "Bump road: 1 = left track, 2 = right track, 3 = both")
        self.add_integer_parameter("Solver.SubSteps", "substeps", 1, 1000,
                                   "RK4 steps per communication step")

