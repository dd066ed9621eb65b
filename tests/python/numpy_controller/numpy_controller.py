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

Build: ``python -m pythonfmu build -f numpy_controller.py -d <dir>`` writes
``NumpyController.fmu``.
"""

from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

STATIONS = (1, 2, 3, 4)
LX = (2.8, 2.8, -2.0, -2.0)
LY = (-1.0, 1.0, -1.0, 1.0)
C_SKY = 3.0e4
RATING = 80e3
RATES = ("body.vz", "body.pitchRate", "body.rollRate")

UNITS = {"N": {"kg": 1, "m": 1, "s": -2}, "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1}}


class UnitReal(Real):
    """A PythonFMU Real with a unit attribute (PythonFMU 0.7 writes none)."""

    def __init__(self, name, unit=None, **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self) -> Element:
        node = super().to_xml()
        if self.unit is not None:
            node.find("Real").set("unit", self.unit)
        return node


class NumpyController(Fmi2Slave):
    author = "CFABC reference implementation contributors"
    description = "Skyhook damper computed with numpy (a test controller)"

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

    def to_xml(self, model_options=dict()) -> Element:
        root = super().to_xml(model_options)
        units = Element("UnitDefinitions")
        for name, exponents in UNITS.items():
            SubElement(SubElement(units, "Unit", {"name": name}), "BaseUnit",
                       {k: str(v) for k, v in exponents.items()})
        root.insert(list(root).index(root.find("CoSimulation")) + 1, units)
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        if outputs is not None:
            initial = SubElement(structure, "InitialUnknowns")
            for unknown in outputs:
                unknown.set("dependencies", "")
                SubElement(initial, "Unknown", {"index": unknown.get("index"), "dependencies": ""})
        return root

    def update(self):
        self.force = np.clip(-C_SKY * (self.j @ self.rates), -RATING, RATING)

    def exit_initialization_mode(self):
        self.update()

    def do_step(self, current_time: float, step_size: float) -> bool:
        self.update()
        return True
