"""A controller that speaks the interface and then fails mid-run: the suite's test of a
third-party controller returning an error (tests/python/test_suite.py).

Until ``fault.time`` it is a plain skyhook on the body heave rate (every actuator
``F = -c vz``); from the first step that starts at or after ``fault.time`` its doStep
raises, which PythonFMU reports as fmi2Error (returning False would be fmi2Discard).
Build: ``python -m pythonfmu build -f failing.py -d <dir>`` writes ``Failing.fmu``.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

FAULT_TIME = 0.05
C_SKY = 1.2e5


class Failing(Fmi2Slave):
    author = "CFABC reference implementation contributors"
    description = "Heave skyhook that returns fmi2Error from doStep once t >= fault.time (a test fixture)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.vz = 0.0
        self.force = 0.0
        self.fault_time = FAULT_TIME
        self.register_variable(Real("body.vz", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    start=0.0, getter=lambda: self.vz, setter=self._set_vz))
        for i in (1, 2, 3, 4):
            self.register_variable(Real(f"actuator[{i}].force", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous, getter=lambda: self.force))
        self.register_variable(Real("fault.time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, start=FAULT_TIME,
                                    getter=lambda: self.fault_time, setter=self._set_fault_time))

    def _set_vz(self, value):
        self.vz = float(value)

    def _set_fault_time(self, value):
        self.fault_time = float(value)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if current_time >= self.fault_time:
            raise RuntimeError(f"injected fault at t = {current_time:g} s")
        self.force = -C_SKY / 4 * self.vz
        return True
