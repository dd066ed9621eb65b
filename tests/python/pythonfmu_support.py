"""What PythonFMU 0.7 leaves out and the PythonFMUs of tests/python need: units (the
``unit`` attribute and UnitDefinitions), honest ModelStructure dependencies, and the
controller side of ``shared/spec/interface.md``.

Every FMU whose script imports this module packs it as a project file, and ``pythonfmu
build`` imports the script before it packs anything, so this folder must be importable
then (``fmu_helpers.build_pythonfmu`` does both):

    PYTHONPATH=tests/python python -m pythonfmu build -f SCRIPT tests/python/pythonfmu_support.py -d DIR

PythonFMU (the builder and the FMU's loader alike) takes the Fmi2Slave subclass deepest in
the script's namespace for the model, so a script's own class must derive from the classes
here, never be one of them.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

#: the units these FMUs use -> SI exponents of the FMI 2.0 BaseUnit
SI = {
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N/(m.s)": {"kg": 1, "s": -3},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m/(rad.s)": {"kg": 1, "m": 2, "s": -3, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
}


def si_units(*names: str) -> dict:
    """``HeldOutputSlave.UNITS`` for the SI units ``names``, in that order."""
    return {name: SI[name] for name in names}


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


class HeldOutputSlave(Fmi2Slave):
    """A slave whose outputs are computed in doStep and held over the next step, so that no
    output depends on an input at the same instant (``dependencies=""``), and whose
    modelDescription defines the units its variables name."""

    #: unit name -> SI exponents of its BaseUnit, or (exponents, factor)
    UNITS: dict = {}

    def initial_unknowns(self) -> list[tuple[str, str]]:
        """InitialUnknowns as (index, dependencies); by default every output, with none."""
        return [(str(i + 1), "") for i, v in enumerate(self.vars.values()) if v.causality == Fmi2Causality.output]

    def to_xml(self, model_options=dict()) -> Element:
        root = super().to_xml(model_options)
        units = Element("UnitDefinitions")
        for name, base in self.UNITS.items():
            exponents, factor = base if isinstance(base, tuple) else (base, 1.0)
            attrs = {k: str(v) for k, v in exponents.items()}
            if factor != 1.0:
                attrs["factor"] = repr(factor)
            SubElement(SubElement(units, "Unit", {"name": name}), "BaseUnit", attrs)
        # UnitDefinitions follow CoSimulation in the FMI 2.0 schema's element order.
        root.insert(list(root).index(root.find("CoSimulation")) + 1, units)
        structure = root.find("ModelStructure")
        for unknown in structure.findall("Outputs/Unknown"):
            unknown.set("dependencies", "")
        initial_unknowns = self.initial_unknowns()
        if initial_unknowns:
            initial = SubElement(structure, "InitialUnknowns")
            for index, dependencies in initial_unknowns:
                SubElement(initial, "Unknown", {"index": index, "dependencies": dependencies})
        return root


class InterfaceController(HeldOutputSlave):
    """A sampled controller of ``shared/spec/interface.md``: every Real kept by name in
    ``self.values``, the forces computed in doStep from the inputs at the start of the step."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.values = {}

    def add(self, name, unit, causality, variability, start=None, description=None):
        """Registers the Real ``name``, kept in ``self.values[name]`` (``start``, or 0.0 until
        the first step writes it); the master may set it unless it is an output."""
        self.values[name] = 0.0 if start is None else float(start)
        setter = None
        if causality != Fmi2Causality.output:
            def setter(value):
                self.values[name] = float(value)
        self.register_variable(UnitReal(
            name, unit=unit, causality=causality, variability=variability, start=start,
            description=description, getter=lambda: self.values[name], setter=setter))

    def add_body_rates(self):
        """The measured body rates ``body.vz``, ``body.pitchRate``, ``body.rollRate`` (inputs)."""
        for name, unit, meaning in (("body.vz", "m/s", "Measured body heave velocity, up positive"),
                                    ("body.pitchRate", "rad/s", "Measured pitch rate, positive lowers the front"),
                                    ("body.rollRate", "rad/s", "Measured roll rate, positive raises the left side")):
            self.add(name, unit, Fmi2Causality.input, Fmi2Variability.continuous, 0.0, meaning)

    def add_forces(self, stations):
        """The outputs ``actuator[i].force`` of ``stations``."""
        for i in stations:
            self.add(f"actuator[{i}].force", "N", Fmi2Causality.output, Fmi2Variability.continuous,
                     description=f"Actuator force at station {i}, positive pushes the body up")

    def add_rating_and_geometry(self, rating, lx, ly):
        """The parameters ``actuator.rating``, ``nominal.lx[i]`` and ``nominal.ly[i]`` (the names
        CfabcController uses, so that a master sets either controller the same way)."""
        self.add("actuator.rating", "N", Fmi2Causality.parameter, Fmi2Variability.fixed, rating,
                 "Per-actuator force rating (the force is clipped to +-rating)")
        for i, (x, y) in enumerate(zip(lx, ly), start=1):
            self.add(f"nominal.lx[{i}]", "m", Fmi2Causality.parameter, Fmi2Variability.fixed, x,
                     f"Signed x coordinate of station {i} from the CG (front positive)")
            self.add(f"nominal.ly[{i}]", "m", Fmi2Causality.parameter, Fmi2Variability.fixed, y,
                     f"Signed y coordinate of station {i} from the CG (left positive)")
