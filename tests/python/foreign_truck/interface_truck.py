"""InterfaceTruck: the truck of ``truck_physics.py`` behind OUR interface
(``shared/spec/interface.md``), as an FMI 2.0 Co-Simulation FMU built with PythonFMU.

The same physics as ``ForeignTruck``; only the interface differs: station i = 1
front-right, 2 front-left, 3 rear-right, 4 rear-left; z up; pitch positive lowers the
front, roll positive raises the left side; SI units; the actuator force positive pushes
the body up; ``tire[i].force`` is the deviation from the static load; ``load.ratio`` is
the payload as a fraction of ``body.mass``; ``road.source`` 0 is the built-in random
road, 2 the built-in bump (1, external road inputs, this truck does not have).

This is what ``ForeignTruckAdapter`` (an SSP system around ForeignTruck) must be
indistinguishable from.

Build: ``build.build_fmu("InterfaceTruck", dest)`` (``python -m pythonfmu build -f interface_truck.py
truck_physics.py fmu_support.py ../pythonfmu_support.py`` with ``..`` on PYTHONPATH)
writes ``InterfaceTruck.fmu``.
"""

from __future__ import annotations

from dataclasses import replace

from pythonfmu import Fmi2Causality, Fmi2Variability
from pythonfmu.default_experiment import DefaultExperiment

from fmu_support import RangedInteger, TruckSlave
from truck_physics import ROAD_BUMP, ROAD_RANDOM, TRACK_BOTH, TRACK_LEFT, TRACK_RIGHT, Truck, TruckError

#: corner index (FL, FR, RL, RR) of station i = 1..4 (FR, FL, RR, RL)
STATION_CORNER = (1, 0, 3, 2)
STATION_NAMES = ("front right", "front left", "rear right", "rear left")
SOURCE_TO_MODE = {0: ROAD_RANDOM, 2: ROAD_BUMP}
SIDE_TO_TRACK = {0: TRACK_BOTH, 1: TRACK_RIGHT, 2: TRACK_LEFT}

UNITS = {
    "m": ({"m": 1}, 1.0),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "m/s2": ({"m": 1, "s": -2}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "rad/s2": ({"rad": 1, "s": -2}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "kg": ({"kg": 1}, 1.0),
    "kg.m2": ({"kg": 1, "m": 2}, 1.0),
    "s": ({"s": 1}, 1.0),
    "m3": ({"m": 3}, 1.0),
    "1/m": ({"m": -1}, 1.0),
}


class InterfaceTruck(TruckSlave):
    author = "CFABC reference implementation contributors (a test vehicle)"
    description = ("Two-axle heavy truck, 7 DOF (the physics of ForeignTruck) behind the interface of "
                   "shared/spec/interface.md")
    UNITS = UNITS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=5.0, step_size=1e-3)
        self.load_ratio = self.params.payload / self.params.mass
        self.road_source = 0
        self.profile_side = 0
        out = lambda: self.truck.outputs  # noqa: E731
        stations = list(enumerate(STATION_CORNER, start=1))

        for n, c in stations:
            self.add_input(f"actuator[{n}].force", "N", c, -1.0,
                           f"Actuator force, {STATION_NAMES[n - 1]} station; positive pushes the body up "
                           "and the wheel down")

        self.add_output("body.z", "m", lambda: -out().z, "Body heave from the nominal static equilibrium, up positive")
        self.add_output("body.vz", "m/s", lambda: -out().vz, "Body heave velocity")
        self.add_output("body.az", "m/s2", lambda: -out().az, "Body vertical acceleration")
        self.add_output("body.pitch", "rad", lambda: -out().theta, "Body pitch, positive lowers the front")
        self.add_output("body.pitchRate", "rad/s", lambda: -out().vtheta, "Body pitch rate")
        self.add_output("body.pitchAcc", "rad/s2", lambda: -out().atheta, "Body pitch acceleration")
        self.add_output("body.roll", "rad", lambda: out().phi, "Body roll, positive raises the left side")
        self.add_output("body.rollRate", "rad/s", lambda: out().vphi, "Body roll rate")
        self.add_output("body.rollAcc", "rad/s2", lambda: out().aphi, "Body roll acceleration")
        for n, c in stations:
            where = STATION_NAMES[n - 1]
            self.add_output(f"suspension[{n}].deflection", "m", lambda c=c: -out().compression[c],
                            f"Suspension deflection dy = z_b - z_u, extension positive, {where} station")
            self.add_output(f"suspension[{n}].velocity", "m/s", lambda c=c: -out().compression_rate[c],
                            f"Suspension deflection rate, {where} station")
            self.add_output(f"wheel[{n}].z", "m", lambda c=c: -out().wheel_z[c],
                            f"Wheel displacement from the static equilibrium, up positive, {where} station")
            self.add_output(f"tire[{n}].force", "N", lambda c=c: out().tyre_load[c] - self.truck.t0[c],
                            f"Dynamic tyre force (deviation from the static load), compression positive, "
                            f"{where} station")
            self.add_output(f"road[{n}].z", "m", lambda c=c: -out().road_z[c],
                            f"Road height actually applied under the wheel, {where} station")
        for n, c in stations:
            self.add_real(f"tire[{n}].staticLoad", "N", Fmi2Causality.calculatedParameter,
                          lambda c=c: self.truck.t0[c], None,
                          f"Static tyre load of the unladen truck, {STATION_NAMES[n - 1]} station")

        p = self.add_parameter
        p("body.mass", "kg", "mass", 1.0, "Nominal sprung mass (the true mass is (1 + load.ratio) times this "
                                          "from load.time on)")
        p("body.Iy", "kg.m2", "iy", 1.0, "Nominal pitch inertia about the CG")
        p("body.Ix", "kg.m2", "ix", 1.0, "Nominal roll inertia about the CG")
        for n, c in stations:
            p(f"suspension[{n}].lx", "m", "x", 1.0, f"x of station {n} from the CG, front positive", index=c)
            p(f"suspension[{n}].ly", "m", "y", -1.0, f"y of station {n} from the CG, left positive", index=c)
        p("suspension.travelLimit", "m", "travel_limit", 1.0, "Suspension travel limit, for reporting")

        def set_ratio(value):
            self.load_ratio = float(value)

        self.add_real("load.ratio", None, Fmi2Causality.parameter, lambda: self.load_ratio, set_ratio,
                      "Load mismatch r: the payload is r times body.mass, from load.time on")
        p("load.time", "s", "payload_time", 1.0, "Time at which the extra load acts (a step)")
        p("load.x", "m", "payload_x", 1.0, "x position of the extra load (front positive)")
        p("load.y", "m", "payload_y", -1.0, "y position of the extra load (left positive)")
        p("road.speed", "m/s", "speed", 1.0, "Vehicle speed")

        def set_source(value):
            if int(value) not in SOURCE_TO_MODE:
                raise TruckError(f"road.source = {int(value)}: this truck has the built-in roads 0 (random) "
                                 "and 2 (bump) only")
            self.road_source = int(value)

        def set_side(value):
            if int(value) not in SIDE_TO_TRACK:
                raise TruckError(f"road.profile.side = {int(value)}: 0 both, 1 right, 2 left")
            self.profile_side = int(value)

        self.register_variable(RangedInteger(
            "road.source", minimum=0, maximum=2, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            description="Road source: 0 = built-in random road, 2 = built-in half-sine bump (road.profile.*); "
                        "1 (external road inputs) is refused: this truck has none",
            getter=lambda: self.road_source, setter=set_source))
        self.add_integer_parameter("road.seed", "road_seed", None, None,
                                   "Seed of the road generator: the same seed gives the same road")
        p("road.Gq", "m3", "road_gq", 1.0, "Road roughness Gq(n0)")
        p("road.n0", "1/m", "road_n0", 1.0, "Reference spatial frequency n0")
        p("road.nc", "1/m", "road_nc", 1.0, "Lower cut-off spatial frequency")
        p("road.correlation", None, "road_coherence", 1.0, "Left/right road correlation")
        p("road.noiseIntensity", None, "road_psd_scale", 2.0,
          "Intensity S_w: the spectrum is 2 S_w Gq n0^2 / (n^2 + nc^2), so 0.5 gives the ISO 8608 one")
        p("road.profile.start", "m", "bump_distance", 1.0,
          "Distance the front axle travels before its wheels reach the bump (road.source = 2)")
        p("road.profile.length", "m", "bump_length", 1.0, "Length of the half-sine bump (road.source = 2)")
        p("road.profile.height", "m", "bump_height", 1.0, "Height of the bump, negative for a pothole")
        self.register_variable(RangedInteger(
            "road.profile.side", minimum=0, maximum=2, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            description="Wheel tracks the bump lies under: 0 = both, 1 = right (stations 1, 3), "
                        "2 = left (stations 2, 4)",
            getter=lambda: self.profile_side, setter=set_side))

    def exit_initialization_mode(self):
        if self.road_source not in SOURCE_TO_MODE:
            raise TruckError(f"road.source = {self.road_source}: this truck has the built-in roads 0 (random) "
                             "and 2 (bump) only")
        if self.profile_side not in SIDE_TO_TRACK:
            raise TruckError(f"road.profile.side = {self.profile_side}: 0 both, 1 right, 2 left")
        self.params = replace(self.params, payload=self.load_ratio * self.params.mass,
                              road_mode=SOURCE_TO_MODE[self.road_source],
                              bump_track=SIDE_TO_TRACK[self.profile_side])
        self.truck = Truck(self.params)
