"""A skyhook controller computed with numpy, as an FMI 2.0 Co-Simulation FMU built with
PythonFMU: the controller of tests/python/test_pythonfmu_runtime.py.

It exists to run a PythonFMU *controller* that imports a package outside the standard
library through the suite (issue 16: the interpreter embedded in the FMU inside
``cosim-run`` used to see none of the packages of the Python running the suite). The law
is the skyhook of ``tests/python/skyhook``, written as matrix algebra: with J the 4x3
matrix of rows [1, -lx_i, ly_i] (station i = 1 front-right, 2 front-left, 3 rear-right,
4 rear-left; pitch positive lowers the front, roll positive raises the left side),

    F = clip(-c J [vz, pitchRate, rollRate], -rating, rating)

computed in doStep from the inputs at the start of the step and held over the next one
(``dependencies=""``). Interface names and units of ``shared/spec/interface.md``.

Build: ``fmu_helpers.build_pythonfmu`` (``python -m pythonfmu build -f numpy_controller.py
../pythonfmu_support.py -d <dir>`` with ``..`` on PYTHONPATH) writes ``NumpyController.fmu``.
"""

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Variability
from pythonfmu_support import HeldOutputSlave, UnitReal, si_units

STATIONS = (1, 2, 3, 4)
LX = (2.8, 2.8, -2.0, -2.0)
LY = (-1.0, 1.0, -1.0, 1.0)
C_SKY = 3.0e4
RATING = 80e3
RATES = ("body.vz", "body.pitchRate", "body.rollRate")


class NumpyController(HeldOutputSlave):
    author = "CFABC reference implementation contributors"
    description = "Skyhook damper computed with numpy (a test controller)"
    UNITS = si_units("N", "m/s", "rad/s")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.j = np.column_stack([np.ones(4), -np.asarray(LX), np.asarray(LY)])
        self.rates = np.zeros(3)
        self.force = np.zeros(4)
        for k, (name, unit) in enumerate(zip(RATES, ("m/s", "rad/s", "rad/s"))):
            self.register_variable(UnitReal(
                name, unit=unit, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                start=0.0, getter=lambda k=k: float(self.rates[k]),
                setter=lambda value, k=k: self.rates.__setitem__(k, float(value))))
        for i in STATIONS:
            self.register_variable(UnitReal(
                f"actuator[{i}].force", unit="N", causality=Fmi2Causality.output,
                variability=Fmi2Variability.continuous, getter=lambda i=i: float(self.force[i - 1]),
                description=f"Actuator force at station {i}, positive pushes the body up"))

    def update(self):
        self.force = np.clip(-C_SKY * (self.j @ self.rates), -RATING, RATING)

    def exit_initialization_mode(self):
        self.update()

    def do_step(self, current_time: float, step_size: float) -> bool:
        self.update()
        return True
