"""The sensitivity study's design (issue 12): the uncertain factors with their ranges, the
strategies run at every design point, and SALib's problem over a choice of factors.

What ``sensitivity`` (the runs), ``sensitivity_analysis`` (the indices) and
``sensitivity_report`` (the report) all read, so that none of them imports another for it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from . import names as N

MORRIS_LEVELS = 4
#: the cubic term eps*ka*dy^3 "adds more than this" to the linear spring force ka*dy
HARDENING_SHARE = 0.10

#: the strategies run at every design point: (label, mode, CBC gains as a multiple of k1, kb1)
STRATEGIES: dict[str, tuple[str, int, float | None]] = {
    "cfabc": ("CFABC", N.MODE_CFABC, None),
    "cbc": ("CBC, equal gains", N.MODE_CBC, 1.0),
    "cbc2": ("CBC, twice the gains", N.MODE_CBC, 2.0),
}
BASELINES = ("cbc", "cbc2")


# --------------------------------------------------------------------------- factors

@dataclass(frozen=True)
class Factor:
    """One uncertain input: its range (chosen before any result was seen) and why."""

    key: str
    label: str
    unit: str
    lo: float
    hi: float
    #: sampled uniformly in log10(value) rather than in value
    log: bool
    basis: str
    #: for the table: value x scale in ``shown_unit``
    scale: float = 1.0
    shown_unit: str = ""

    @property
    def bounds(self) -> tuple[float, float]:
        """The range in SALib's coordinates."""
        return (math.log10(self.lo), math.log10(self.hi)) if self.log else (self.lo, self.hi)

    def value(self, coord: float) -> float:
        return 10.0 ** coord if self.log else float(coord)


# The ranges below were fixed, with their basis, before the first full run (issue 12:
# "ranges are chosen before the results are seen; say so and keep them"). Do not move
# them toward a result; a new range is a new study and belongs in a new commit that says so.
# Principle: what the paper states (m, r, Gq, v) varies only over what its text leaves
# open; what it does not state varies over the heavy-vehicle literature's or the physics'
# plausible span.
FACTORS: tuple[Factor, ...] = (
    Factor("eps", "cubic stiffness eps", "1/m2", 10.0, 150.0, True,
           "not in the paper; reconstruction 50 (+12.5 % spring force at 5 cm). 10 is a nearly linear "
           "steel spring (+2.5 % at 5 cm), 150 a strongly progressive air or leaf spring (+37.5 % at 5 cm, "
           "+150 % at 10 cm, as near a bump stop)"),
    Factor("cb_ratio", "asymmetric damping cb / ca", "-", 0.0, 0.6, False,
           "not in the paper; reconstruction 0.3. 0 is a symmetric damper, 0.6 makes rebound 4x compression "
           "damping ((ca + cb) / (ca - cb)); truck dampers are built with 2-4x; cb < ca keeps the damper "
           "dissipative (equations.md)"),
    Factor("cc_ratio", "square-root damping cc / ca", "(m/s)^0.5", 0.0, 0.3, False,
           "not in the paper; reconstruction 0.1 (the square-root term equals the linear one at 0.01 m/s). "
           "0.3 moves that point to 0.09 m/s, a strongly digressive (blow-off) valve"),
    Factor("ka_scale", "suspension stiffness ka", "x reconstruction", 0.6, 1.8, True,
           "not in the paper; reconstruction 4.5e5 / 6.0e5 N/m (body heave 1.29 Hz). The body modes move "
           "with the square root, to about 1.0-1.7 Hz, the span of heavy-vehicle sprung-mass modes "
           "(air springs low, steel leaf springs high)"),
    Factor("ca_scale", "suspension damping ca", "x reconstruction", 0.5, 2.0, True,
           "not in the paper; reconstruction 2.4e4 / 3.2e4 N.s/m (about 25 % of critical); "
           "x0.5-x2 spans 12-50 %, passive truck dampers are 10-40 %. cb and cc follow ca through their ratios"),
    Factor("kw_scale", "tyre stiffness kw", "x reconstruction", 0.7, 1.4, True,
           "not in the paper; reconstruction 1.0e6 / 2.5e6 N/m (single front, dual rear tandem); truck tyre "
           "radial stiffness moves about +-30 % with inflation pressure and load"),
    Factor("mu_scale", "unsprung masses mu", "x reconstruction", 0.7, 1.5, True,
           "not in the paper; reconstruction 500 / 1200 kg per station (1.0 t front axle, 2.4 t rear "
           "tandem); steer axles weigh 0.7-1.1 t, drive axles 1.0-1.5 t each"),
    Factor("mass", "nominal sprung mass m", "kg", 20600.0, 27400.0, False,
           "paper: 24 t, without saying whether sprung or gross; +-3.4 t, the reconstruction's axles. "
           "The controller's nominal mass and inertias follow (the designer knows the empty vehicle)",
           1e-3, "t"),
    Factor("ry", "pitch radius of gyration", "m", 2.0, 3.0, False,
           "not in the paper; Iy = m ry^2, reconstruction 2.5 m; published truck data: 2.0 m for a 10 t "
           "chassis, 4.0 m for a 13.6 m trailer (parameters.md)"),
    Factor("rx", "roll radius of gyration", "m", 0.7, 1.1, False,
           "not in the paper; Ix = m rx^2, reconstruction 1.0 m; the same sources give 0.7-1.1 m"),
    Factor("load_ratio", "overload ratio r", "-", 0.3, 0.5, False,
           "paper: 40 %; of the sprung or of the gross mass, with or without the axles, moves it by up to "
           "about +-0.06; the range doubles that"),
    Factor("load_x", "overload position x_L", "m", -0.5, 0.5, False,
           "not in the paper (reconstruction 0, at the CG); the payload's centre within +-0.5 m of the CG "
           "lengthwise, on a 4.8 m wheelbase"),
    Factor("load_y", "overload position y_L", "m", -0.2, 0.2, False,
           "not in the paper (reconstruction 0); an off-centre crane load, up to 20 % of the 1.0 m half track"),
    Factor("gq", "road roughness Gq(n0)", "m3", 1280e-6, 5120e-6, True,
           "paper: 2560e-6 (class E). The white-noise convention alone (S_w = 0.5 or 1, parameters.md) "
           "doubles the effective spectrum; x/2 either way spans the readings (class D's top to class E's middle)",
           1e6, "1e-6 m3"),
    Factor("speed", "speed v", "km/h", 15.0, 25.0, False,
           "paper: 20 km/h; +-25 % for a driver holding a site speed (moves the road's temporal "
           "bandwidth and the rear-axle delay)"),
    Factor("rating", "actuator rating", "N", 50e3, 150e3, True,
           "not in the paper; reconstruction 80 kN per strut; hydraulic struts of heavy-vehicle active "
           "suspensions are rated about 50-150 kN (the overload alone needs 20-27.5 kN each)", 1e-3, "kN"),
    Factor("k1", "position gain k1", "1/s", 1.5, 6.0, True,
           "not in the paper (\"low, flexible\"); reconstruction 3, x/2 either way. CFABC's in all three "
           "channels; equal-gain CBC uses the same, the doubled CBC twice"),
    Factor("kb1", "velocity gain kb1", "1/s", 3.0, 12.0, True,
           "not in the paper; reconstruction 6, x/2 either way; shared with CBC as k1 is"),
    Factor("zw", "learning rate zw", "-", 1.0, 25.0, True,
           "not in the paper; reconstruction 5 (learns the overload in about 1 s), x/5 either way"),
    Factor("gamma", "leakage gamma", "-", 1e-3, 1e-1, True,
           "not in the paper; reconstruction 0.01, x/10 either way"),
    Factor("rbf_width", "RBF width b", "-", 0.5, 2.0, True,
           "not in the paper; reconstruction 1 with centres 0.5 apart on [-1, 1]: from barely overlapping "
           "(0.5) to very smooth (2)"),
    Factor("ref_cutoff", "reference cut-off f_ref", "Hz", 0.15, 0.6, True,
           "not in the paper (the terrain-following reference is the reconstruction's, equations.md 8); "
           "0.3 Hz x/2 either way, below the body modes; it is CBC's reference too"),
)
FACTOR_BY_KEY = {f.key: f for f in FACTORS}
#: the factors that only CFABC reads (CBC runs do not set them, so CBC runs that differ only
#: in these are one run)
CFABC_ONLY = ("zw", "gamma", "rbf_width")


def problem(names: Sequence[str]) -> dict[str, Any]:
    """SALib's problem over the factors ``names`` (in SALib's coordinates: log10 for log factors)."""
    return {"num_vars": len(names), "names": list(names), "bounds": [list(FACTOR_BY_KEY[n].bounds) for n in names]}
