"""What both truck front-ends share: a PythonFMU 0.7 slave around ``truck_physics.Truck``
with units, Integer ranges and an honest ModelStructure.

PythonFMU 0.7 writes neither units nor min/max: UnitDefinitions with BaseUnit factors
and ``unit`` attributes come from ``tests/python/pythonfmu_support.py`` (packed beside
this module), Integer ``min``/``max`` from here. The outputs are computed in doStep (and
at the end of initialization, with no actuator force yet), so they never depend on the
inputs at the same instant: ``dependencies=""`` under Outputs (``HeldOutputSlave``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from xml.etree.ElementTree import Element

from pythonfmu import Fmi2Causality, Fmi2Variability, Integer
from pythonfmu_support import HeldOutputSlave, UnitReal

from truck_physics import Truck, TruckError, TruckParams

DEG = math.pi / 180.0


class RangedInteger(Integer):
    """A PythonFMU Integer with min and max."""

    def __init__(self, name, minimum=None, maximum=None, **kwargs):
        super().__init__(name, **kwargs)
        self.minimum, self.maximum = minimum, maximum

    def to_xml(self) -> Element:
        node = super().to_xml()
        typed = node.find("Integer")
        if self.minimum is not None:
            typed.set("min", str(self.minimum))
        if self.maximum is not None:
            typed.set("max", str(self.maximum))
        return node


class TruckSlave(HeldOutputSlave):
    """The truck behind an interface that a subclass declares with the add_* methods.

    ``self.params`` (SI, SAE frame) collects the parameters until initialization ends;
    then the truck is built from them. ``self.actuator`` holds the actuator forces of the
    next step (N, tension positive, FL FR RL RR), written by the input setters.
    """

    #: name -> (BaseUnit exponents, factor); a subclass lists the units it uses
    UNITS: dict = {}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.params = TruckParams()
        self.truck = Truck(self.params)
        self.actuator = [0.0] * 4

    # ----------------------------------------------------------------- declaring

    def add_real(self, name, unit, causality, getter, setter=None, description=None,
                 variability=None):
        if variability is None:
            variability = (Fmi2Variability.fixed if causality in (Fmi2Causality.parameter,
                                                                  Fmi2Causality.calculatedParameter)
                           else Fmi2Variability.continuous)
        if unit is not None and unit not in self.UNITS:
            raise KeyError(f"{name}: unit {unit!r} is not in {type(self).__name__}.UNITS")
        self.register_variable(UnitReal(name, unit=unit, causality=causality, variability=variability,
                                        description=description, getter=getter, setter=setter))

    def add_parameter(self, name, unit, field_name, to_si=1.0, description=None, index=None):
        """A Real parameter: the value in this interface's unit is ``field / to_si``
        (``to_si`` may be negative, for a sign convention), or element ``index`` of a
        per-corner tuple field."""
        def get():
            value = getattr(self.params, field_name)
            return (value if index is None else value[index]) / to_si

        def set_(value):
            si = float(value) * to_si
            if index is None:
                self.params = replace(self.params, **{field_name: si})
            else:
                values = list(getattr(self.params, field_name))
                values[index] = si
                self.params = replace(self.params, **{field_name: tuple(values)})

        self.add_real(name, unit, Fmi2Causality.parameter, get, set_, description)

    def add_integer_parameter(self, name, field_name, minimum, maximum, description, to_field=None,
                              from_field=None):
        to_field = to_field or (lambda v: v)
        from_field = from_field or (lambda v: v)

        def set_(value):
            value = int(value)
            if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
                # Refused when set, naming the variable, rather than at the end of initialization.
                raise TruckError(f"{name} = {value} is outside [{minimum}, {maximum}]")
            self.params = replace(self.params, **{field_name: to_field(value)})

        self.register_variable(RangedInteger(
            name, minimum=minimum, maximum=maximum, causality=Fmi2Causality.parameter,
            variability=Fmi2Variability.fixed, description=description,
            getter=lambda: from_field(getattr(self.params, field_name)), setter=set_))

    def add_output(self, name, unit, getter, description):
        self.add_real(name, unit, Fmi2Causality.output, getter, None, description)

    def add_input(self, name, unit, corner, to_si, description):
        """An actuator force input at corner ``corner``: SI tension = value * to_si."""
        def set_(value):
            self.actuator[corner] = float(value) * to_si

        self.add_real(name, unit, Fmi2Causality.input, lambda: self.actuator[corner] / to_si, set_,
                      description)

    # ----------------------------------------------------------------- FMI

    def exit_initialization_mode(self):
        # The parameters are final now; the truck starts at rest at the equilibrium of
        # the unladen truck, no actuator force applied yet.
        self.truck = Truck(self.params)

    def do_step(self, current_time: float, step_size: float) -> bool:
        self.truck.step(current_time, step_size, self.actuator)
        return True

    def initial_unknowns(self) -> list[tuple[str, str]]:
        # At the end of initialization the outputs and the calculated parameters follow
        # from the parameters alone (the actuator inputs act from the first step on).
        variables = list(self.vars.values())
        parameters = " ".join(str(i + 1) for i, v in enumerate(variables) if v.causality == Fmi2Causality.parameter)
        return [(str(i + 1), parameters) for i, v in enumerate(variables)
                if v.causality in (Fmi2Causality.output, Fmi2Causality.calculatedParameter)]
