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

Build: ``python -m pythonfmu build -f skyhook.py -d <dir>`` writes ``Skyhook.fmu``.
PythonFMU 0.7 has no units; this module adds them (UnitDefinitions and the
``unit`` attribute), since the interface fixes names *and* units.
"""

from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

STATIONS = (1, 2, 3, 4)
LX = (2.8, 2.8, -2.0, -2.0)
LY = (-1.0, 1.0, -1.0, 1.0)
C_SKY = 3.0e4
RATING = 80e3

# name -> SI exponents of the FMI 2.0 BaseUnit
UNITS = {
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
}


class UnitReal(Real):
    """A PythonFMU Real with a unit attribute."""

    def __init__(self, name, unit=None, **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self) -> Element:
        node = super().to_xml()
        if self.unit is not None:
            node.find("Real").set("unit", self.unit)
        return node


class Skyhook(Fmi2Slave):
    author = "CFABC reference implementation contributors"
    description = ("Skyhook damper for the HeavyVehicle7Dof plant: F_i = -c (vz - lx_i pitchRate "
                   "+ ly_i rollRate), clipped to the actuator rating")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.values = {}

        def add(name, unit, causality, variability, start=None, description=None):
            self.values[name] = 0.0 if start is None else float(start)
            setter = None
            if causality != Fmi2Causality.output:
                def setter(value, name=name):
                    self.values[name] = float(value)
            self.register_variable(UnitReal(
                name, unit=unit, causality=causality, variability=variability, start=start,
                description=description, getter=lambda name=name: self.values[name], setter=setter))

        for name, unit, meaning in (("body.vz", "m/s", "Measured body heave velocity, up positive"),
                                    ("body.pitchRate", "rad/s", "Measured pitch rate, positive lowers the front"),
                                    ("body.rollRate", "rad/s", "Measured roll rate, positive raises the left side")):
            add(name, unit, Fmi2Causality.input, Fmi2Variability.continuous, 0.0, meaning)
        for i in STATIONS:
            add(f"actuator[{i}].force", "N", Fmi2Causality.output, Fmi2Variability.continuous,
                description=f"Actuator force at station {i}, positive pushes the body up")
        add("skyhook.c", "N.s/m", Fmi2Causality.parameter, Fmi2Variability.fixed, C_SKY,
            "Skyhook damping coefficient per station")
        add("actuator.rating", "N", Fmi2Causality.parameter, Fmi2Variability.fixed, RATING,
            "Per-actuator force rating (the force is clipped to +-rating)")
        for i, (lx, ly) in enumerate(zip(LX, LY), start=1):
            add(f"nominal.lx[{i}]", "m", Fmi2Causality.parameter, Fmi2Variability.fixed, lx,
                f"Signed x coordinate of station {i} from the CG (front positive)")
            add(f"nominal.ly[{i}]", "m", Fmi2Causality.parameter, Fmi2Variability.fixed, ly,
                f"Signed y coordinate of station {i} from the CG (left positive)")

    def to_xml(self, model_options=dict()) -> Element:
        root = super().to_xml(model_options)
        # UnitDefinitions follow CoSimulation in the FMI 2.0 schema's element order.
        units = Element("UnitDefinitions")
        for name, exponents in UNITS.items():
            unit = SubElement(units, "Unit", {"name": name})
            SubElement(unit, "BaseUnit", {k: str(v) for k, v in exponents.items()})
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, units)
        # The outputs are held over a step: no direct dependency on the inputs.
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        if outputs is not None:
            initial = SubElement(structure, "InitialUnknowns")
            for unknown in outputs:
                unknown.set("dependencies", "")
                SubElement(initial, "Unknown", {"index": unknown.get("index"), "dependencies": ""})
        return root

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
