"""A linear heave/pitch/roll body on four struts, computed with numpy, as an FMI 2.0
Co-Simulation FMU built with PythonFMU: the plant of tests/python/test_pythonfmu_runtime.py.

It exists to run a PythonFMU *plant* that imports numpy through ``cosim-run`` (issue 16:
such a run used to abort at exit), so it speaks enough of the plant side of
``shared/spec/interface.md`` to couple with CfabcController by names: it takes
``actuator[i].force`` (N, positive pushes the body up) and gives ``body.z``, ``body.vz``,
``body.az``, ``body.pitch``, ``body.pitchRate``, ``body.pitchAcc``, ``body.roll``,
``body.rollRate``, ``body.rollAcc`` and ``suspension[i].deflection``, station i =
1 front-right, 2 front-left, 3 rear-right, 4 rear-left.

The body (mass m, pitch inertia Iy, roll inertia Ix) stands on four linear spring-dampers
(k, c) on rigid wheels on a flat road, so the deflection of strut i is the height of the
body point above it, ``dy_i = z - lx_i pitch + ly_i roll`` (pitch positive lowers the
front, roll positive raises the left side; lx front positive, ly left positive). With
q = [z, pitch, roll] and J the 4x3 matrix of rows [1, -lx_i, ly_i]:

    diag(m, Iy, Ix) q'' = -k J'J q - c J'J q' + J' F

The state x = [q, q'] advances over a step with the force held (zero-order hold) by the
exact discretization x+ = Ad x + Bd F, [[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] h),
expm by scaling and squaring of a Taylor series (numpy only). The accelerations are
those of the state and the forces at the end of the step. ``body.z0`` is the initial
heave, so that the body has something to settle from.

Build: ``fmu_helpers.build_pythonfmu`` (``python -m pythonfmu build -f numpy_plant.py
../pythonfmu_support.py -d <dir>`` with ``..`` on PYTHONPATH) writes ``NumpyPlant.fmu``.
"""

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Variability
from pythonfmu_support import HeldOutputSlave, UnitReal, si_units

STATIONS = (1, 2, 3, 4)
LX = (2.8, 2.8, -2.0, -2.0)
LY = (-1.0, 1.0, -1.0, 1.0)


PARAMETERS = (  # name, unit, start, description
    ("body.mass", "kg", 24000.0, "Body mass"),
    ("body.Iy", "kg.m2", 1.5e5, "Body pitch inertia"),
    ("body.Ix", "kg.m2", 2.4e4, "Body roll inertia"),
    ("strut.k", "N/m", 5.0e5, "Stiffness of each strut"),
    ("strut.c", "N.s/m", 3.0e4, "Damping of each strut"),
    ("body.z0", "m", 0.05, "Initial heave"),
)


def expm(a: np.ndarray) -> np.ndarray:
    """exp(a) by scaling and squaring a Taylor series: plenty for the small, well-scaled
    matrices of one communication step."""
    norm = np.linalg.norm(a, 1)
    squarings = max(0, int(np.ceil(np.log2(norm / 0.25)))) if norm > 0.25 else 0
    scaled = a / 2.0**squarings
    term, total = np.eye(a.shape[0]), np.eye(a.shape[0])
    for n in range(1, 20):
        term = term @ scaled / n
        total = total + term
    for _ in range(squarings):
        total = total @ total
    return total


def model(mass: float, iy: float, ix: float, k: float, c: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (6x6), B (6x4) of x' = A x + B F, and J (4x3)."""
    j = np.column_stack([np.ones(4), -np.asarray(LX), np.asarray(LY)])
    m_inv = np.diag([1.0 / mass, 1.0 / iy, 1.0 / ix])
    a = np.zeros((6, 6))
    a[:3, 3:] = np.eye(3)
    a[3:, :3] = -k * m_inv @ j.T @ j
    a[3:, 3:] = -c * m_inv @ j.T @ j
    b = np.zeros((6, 4))
    b[3:, :] = m_inv @ j.T
    return a, b, j


class NumpyPlant(HeldOutputSlave):
    """The outputs are states (and accelerations of the held force, which the master sets
    before the step): none depends on the inputs at the same instant."""

    author = "CFABC reference implementation contributors"
    description = "Linear heave/pitch/roll body on four spring-damper struts, stepped with numpy (a test plant)"
    UNITS = si_units("N", "N/m", "N.s/m", "kg", "kg.m2", "m", "m/s", "m/s2", "rad", "rad/s", "rad/s2")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.params = {name: start for name, _, start, _ in PARAMETERS}
        self.force = np.zeros(4)
        self.x = np.zeros(6)
        self.xdot = np.zeros(6)
        self.deflection = np.zeros(4)
        self.a = self.b = self.j = None
        self.discrete = (None, None, None)  # (h, Ad, Bd)

        for name, unit, start, description in PARAMETERS:
            self.register_variable(UnitReal(
                name, unit=unit, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                start=start, description=description, getter=lambda name=name: self.params[name],
                setter=lambda value, name=name: self.params.__setitem__(name, float(value))))
        for i in STATIONS:
            self.register_variable(UnitReal(
                f"actuator[{i}].force", unit="N", causality=Fmi2Causality.input,
                variability=Fmi2Variability.continuous, start=0.0,
                description=f"Actuator force at station {i}, positive pushes the body up",
                getter=lambda i=i: float(self.force[i - 1]),
                setter=lambda value, i=i: self.force.__setitem__(i - 1, float(value))))
        states = (("body.z", "m", 0), ("body.pitch", "rad", 1), ("body.roll", "rad", 2),
                  ("body.vz", "m/s", 3), ("body.pitchRate", "rad/s", 4), ("body.rollRate", "rad/s", 5))
        for name, unit, k in states:
            self.output(name, unit, lambda k=k: float(self.x[k]))
        for name, unit, k in (("body.az", "m/s2", 3), ("body.pitchAcc", "rad/s2", 4), ("body.rollAcc", "rad/s2", 5)):
            self.output(name, unit, lambda k=k: float(self.xdot[k]))
        for i in STATIONS:
            self.output(f"suspension[{i}].deflection", "m", lambda i=i: float(self.deflection[i - 1]))

    def output(self, name, unit, getter):
        self.register_variable(UnitReal(name, unit=unit, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous, getter=getter))

    def exit_initialization_mode(self):
        p = self.params
        self.a, self.b, self.j = model(p["body.mass"], p["body.Iy"], p["body.Ix"], p["strut.k"], p["strut.c"])
        self.x = np.zeros(6)
        self.x[0] = p["body.z0"]
        self.update()

    def update(self):
        self.xdot = self.a @ self.x + self.b @ self.force
        self.deflection = self.j @ self.x[:3]

    def do_step(self, current_time: float, step_size: float) -> bool:
        h, ad, bd = self.discrete
        if h != step_size:
            augmented = np.zeros((10, 10))
            augmented[:6, :6] = self.a * step_size
            augmented[:6, 6:] = self.b * step_size
            e = expm(augmented)
            h, ad, bd = step_size, e[:6, :6], e[:6, 6:]
            self.discrete = (h, ad, bd)
        self.x = ad @ self.x + bd @ self.force
        self.update()
        return True
