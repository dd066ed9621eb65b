"""A skyhook damper as an FMI 2.0 Co-Simulation FMU, built with PythonFMU.

A controller from another FMU toolchain, written to the interface contract of
``shared/spec/interface.md``: it reads the plant's measurements ``body.vz``,
``body.pitchRate`` and ``body.rollRate`` and writes ``actuator[i].force`` (N,
positive pushes the body up), station i = 1 front-right, 2 front-left,
3 rear-right, 4 rear-left, with the same names and units as the plant.

The law, per station: the vertical velocity of the body point above the station,
``zdot_i = vz - lx_i * pitchRate + ly_i * rollRate`` (pitch positive lowers the
front, roll positive raises the left side; lx front positive, ly left positive),
and the force ``F_i = clip(-c * zdot_i, -rating, rating)``.  The parameter names
of the geometry and the rating are the ones CfabcController uses
(``nominal.lx[i]``, ``nominal.ly[i]``, ``actuator.rating``), so a master can set
either controller the same way.

The force is computed in doStep from the inputs at the start of the step and held
over the next step (a sampled controller), so the outputs do not depend on the
inputs at the same instant: ``dependencies=""``, as for CfabcController.

Build: ``fmu_helpers.build_pythonfmu`` (``python -m pythonfmu build -f skyhook.py
../pythonfmu_support.py -d <dir>`` with ``..`` on PYTHONPATH) writes ``Skyhook.fmu``.
PythonFMU 0.7 has no units; ``pythonfmu_support`` adds them (UnitDefinitions and the
``unit`` attribute), since the interface fixes names *and* units.
"""

from pythonfmu import Fmi2Causality, Fmi2Variability
from pythonfmu_support import InterfaceController, si_units

STATIONS = (1, 2, 3, 4)
LX = (2.8, 2.8, -2.0, -2.0)
LY = (-1.0, 1.0, -1.0, 1.0)
C_SKY = 3.0e4
RATING = 80e3


class Skyhook(InterfaceController):
    author = "CFABC reference implementation contributors"
    description = ("Skyhook damper for the HeavyVehicle7Dof plant: F_i = -c (vz - lx_i pitchRate "
                   "+ ly_i rollRate), clipped to the actuator rating")
    UNITS = si_units("N", "N.s/m", "m", "m/s", "rad/s")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.add_body_rates()
        self.add_forces(STATIONS)
        self.add("skyhook.c", "N.s/m", Fmi2Causality.parameter, Fmi2Variability.fixed, C_SKY,
                 "Skyhook damping coefficient per station")
        self.add_rating_and_geometry(RATING, LX, LY)

    def force(self, i: int) -> float:
        v = self.values
        velocity = (v["body.vz"] - v[f"nominal.lx[{i}]"] * v["body.pitchRate"]
                    + v[f"nominal.ly[{i}]"] * v["body.rollRate"])
        rating = v["actuator.rating"]
        f = -v["skyhook.c"] * velocity
        return max(-rating, min(rating, f)) if rating > 0 else f

    def exit_initialization_mode(self):
        self.update()

    def update(self):
        for i in STATIONS:
            self.values[f"actuator[{i}].force"] = self.force(i)

    def do_step(self, current_time: float, step_size: float) -> bool:
        self.update()
        return True
