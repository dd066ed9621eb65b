"""The paper's experiment: scenario, strategies, runs over seeds, metrics, fair protocol."""

from __future__ import annotations

import math
import os
import tempfile
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import metrics as mt
from . import names as N
from .master import Fmu, RunRecord, RunSpec, StudyError, load_fmu, output_dependencies, simulate

#: the paper's reductions of CFABC against CBC (RMS vertical, pitch, roll acceleration)
PAPER_REDUCTION = {"heave": 19.0, "pitch": 13.0, "roll": 35.0}


@dataclass(frozen=True)
class Scenario:
    """The paper's scenario (section 4.1-4.2), every number a parameter."""

    duration: float = 20.0
    step: float = 1e-3
    load_ratio: float = 0.4
    load_time: float = 0.0
    load_x: float = 0.0
    load_y: float = 0.0
    speed_kmh: float = 20.0
    gq: float = 2560e-6
    n0: float = 0.1
    nc: float = 0.011
    correlation: float = 0.6
    noise_intensity: float = 0.5
    reference_mode: int = N.REFERENCE_TERRAIN
    ride_window: float = 5.0

    @property
    def window(self) -> float:
        """Ride-height window: the last 5 s, or the last half of a shorter run."""
        return min(self.ride_window, 0.5 * self.duration)

    def plant_params(self, seed: int) -> dict:
        return {
            N.LOAD_RATIO: self.load_ratio, N.LOAD_TIME: self.load_time,
            N.LOAD_X: self.load_x, N.LOAD_Y: self.load_y,
            N.ROAD_SOURCE: 0, N.ROAD_SEED: int(seed), N.ROAD_SPEED: self.speed_kmh / 3.6,
            N.ROAD_GQ: self.gq, N.ROAD_N0: self.n0, N.ROAD_NC: self.nc,
            N.ROAD_CORRELATION: self.correlation, N.ROAD_NOISE: self.noise_intensity,
        }

    def controller_params(self) -> dict:
        return {N.REFERENCE_MODE: self.reference_mode}

    def describe(self) -> str:
        return (f"{self.load_ratio:.0%} overload from t = {self.load_time:g} s, ISO 8608 road "
                f"Gq(n0) = {self.gq * 1e6:g}e-6 m3 (n0 = {self.n0:g} 1/m, nc = {self.nc:g} 1/m, "
                f"left/right correlation {self.correlation:g}), {self.speed_kmh:g} km/h, "
                f"{self.duration:g} s at {self.step * 1e3:g} ms, "
                f"{['zero', 'terrain-following', 'external'][self.reference_mode]} reference")


Gains = tuple[tuple[str, float, float], ...]  # ((channel, k1, kb1), ...)


@dataclass(frozen=True)
class Strategy:
    key: str
    label: str
    mode: int
    cbc_gains: Gains | None = None
    short: str = ""

    def controller_params(self) -> dict:
        p = {N.MODE: self.mode}
        for c, k1, kb1 in self.cbc_gains or ():
            p[N.cbc_k1(c)] = k1
            p[N.cbc_kb1(c)] = kb1
        return p

    @property
    def cache_key(self):
        return (self.mode, self.cbc_gains)


STRATEGY_KEYS = ("passive", "cbc", "cbc-high", "cfabc", "cfabc-leso")
HIGH_GAINS = (6.0, 12.0)
DEFAULT_SWEEP = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0)
QUICK_SWEEP = (1.0, 2.0, 4.0, 8.0)


def equal_gains(controller: Fmu | None) -> dict[str, tuple[float, float]]:
    """CFABC's linear gains (k1, kb1) per channel, read from the controller's start values."""
    out = {}
    for c in N.CHANNELS:
        k1, kb1 = 3.0, 6.0
        if controller is not None:
            if controller.has(N.cfabc_k1(c)) and controller.start(N.cfabc_k1(c)) is not None:
                k1 = float(controller.start(N.cfabc_k1(c)))
            if controller.has(N.cfabc_kb1(c)) and controller.start(N.cfabc_kb1(c)) is not None:
                kb1 = float(controller.start(N.cfabc_kb1(c)))
        out[c] = (k1, kb1)
    return out


def cbc_scaled(eq: dict[str, tuple[float, float]], scale: float) -> Gains:
    return tuple((c, eq[c][0] * scale, eq[c][1] * scale) for c in N.CHANNELS)


def _fmt_gains(g: Gains) -> str:
    ks = {(k1, kb1) for _, k1, kb1 in g}
    if len(ks) == 1:
        k1, kb1 = ks.pop()
        return f"k1 = {k1:g}, kb1 = {kb1:g}"
    return "; ".join(f"{c}: k1 = {k1:g}, kb1 = {kb1:g}" for c, k1, kb1 in g)


def _short_gains(g: Gains) -> str:
    ks = {(k1, kb1) for _, k1, kb1 in g}
    if len(ks) == 1:
        k1, kb1 = ks.pop()
        return f"{k1:g}/{kb1:g}"
    return "/".join(f"{k1:g},{kb1:g}" for _, k1, kb1 in g)


def strategies(eq: dict[str, tuple[float, float]]) -> dict[str, Strategy]:
    high = tuple((c, *HIGH_GAINS) for c in N.CHANNELS)
    eqg = cbc_scaled(eq, 1.0)
    return {
        "passive": Strategy("passive", "Passive", N.MODE_PASSIVE, short="passive"),
        "cbc": Strategy("cbc", f"CBC, equal gains ({_fmt_gains(eqg)})", N.MODE_CBC, eqg, f"CBC {_short_gains(eqg)}"),
        "cbc-high": Strategy("cbc-high", f"CBC, high gains ({_fmt_gains(high)})", N.MODE_CBC, high,
                             f"CBC {_short_gains(high)}"),
        "cfabc": Strategy("cfabc", "CFABC", N.MODE_CFABC, short="CFABC"),
        "cfabc-leso": Strategy("cfabc-leso", "CFABC with LESO compensation", N.MODE_CFABC_LESO, short="CFABC+LESO"),
    }


def sweep_strategy(eq, scale: float) -> Strategy:
    g = cbc_scaled(eq, scale)
    return Strategy(f"cbc-x{scale:g}", f"CBC x{scale:g} ({_fmt_gains(g)})", N.MODE_CBC, g, f"CBC {_short_gains(g)}")


# --------------------------------------------------------------------------- runs

@dataclass
class Context:
    """What every run needs to know about the pair of FMUs."""

    plant: Fmu
    controller: Fmu
    #: True: the plant's accelerations read after setting the inputs of t_k belong
    #: to the force applied from t_k on (direct feedthrough declared)
    feedthrough: bool = True


def cosimulation_feedthrough(plant: Fmu) -> bool:
    """Whether the plant's body acceleration, stepped as Co-Simulation, answers a new
    actuator force at the same communication point. A declared dependency permits that
    without promising it: an FMU that also offers Model Exchange declares the
    feedthrough of its ODE, while its Co-Simulation outputs may be those of the last
    step. So a declared dependency is measured once: initialize, read, set a force,
    read again."""
    deps = output_dependencies(plant, N.BODY_AZ)
    if not (deps is None or any(d.startswith("actuator[") for d in deps)):
        return False
    force = N.actuator_force(N.STATIONS[0])
    if not (plant.has(force) and plant.has(N.BODY_AZ)):
        return deps is not None
    from .master import _Slave

    probe = _Slave(plant, "feedthrough probe")
    try:
        probe.setup(0.0)
        probe.enter_initialization()
        probe.slave.exitInitializationMode()
        before = probe.get_values([N.BODY_AZ])[N.BODY_AZ]
        probe.set_values({force: 1.0e4})
        return probe.get_values([N.BODY_AZ])[N.BODY_AZ] != before
    finally:
        probe.free()


def make_context(dist: Path, workdir: Path) -> Context:
    plant = load_fmu(Path(dist) / N.PLANT_FMU, workdir)
    controller = load_fmu(Path(dist) / N.CONTROLLER_FMU, workdir)
    return Context(plant, controller, cosimulation_feedthrough(plant))


def run_spec(ctx: Context, scenario: Scenario, strategy: Strategy, seed: int) -> RunSpec:
    ctrl_params = {**scenario.controller_params(), **strategy.controller_params()}
    plant_once = [N.tire_static_load(i) for i in N.STATIONS] + [N.TRAVEL_LIMIT, N.BODY_MASS]
    plant_once += [N.plant_lx(i) for i in N.STATIONS] + [N.plant_ly(i) for i in N.STATIONS]
    ctrl_once = [N.NOMINAL_MASS, N.NOMINAL_IY, N.NOMINAL_IX, N.CANCEL_NOMINAL, N.ACTUATOR_RATING]
    for fn in (N.controller_lx, N.controller_ly, N.controller_ka, N.controller_ca):
        ctrl_once += [fn(i) for i in N.STATIONS]
    return RunSpec(
        plant_params=scenario.plant_params(seed),
        controller_params=ctrl_params,
        duration=scenario.duration,
        step=scenario.step,
        plant_record=N.plant_recorded(),
        controller_record=N.controller_recorded(),
        controller_flags=N.controller_flags(),
        plant_once=plant_once,
        controller_once=ctrl_once,
        # only worth a call per step when the accelerations react to the new inputs
        plant_after_input=list(N.CHANNEL_ACCELERATION.values()) if ctx.feedthrough else [],
        name=f"{strategy.key}-seed{seed}",
    )


@dataclass
class Geometry:
    lx: np.ndarray
    ly: np.ndarray
    nominal: dict  # channel -> nominal mass / inertia
    ka: np.ndarray  # the controller's nominal stiffness and damping per station
    ca: np.ndarray
    travel_limit: float
    rating: float
    body_mass: float
    cancel_nominal: bool


def geometry(rec: RunRecord) -> Geometry:
    o = rec.once

    def station(fn, default):
        vals = [o.get(fn(i)) for i in N.STATIONS]
        return np.array(vals if all(v is not None for v in vals) else default, dtype=float)

    lx = station(N.plant_lx, None) if all(N.plant_lx(i) in o for i in N.STATIONS) else station(N.controller_lx, N.DEFAULT_LX)
    ly = station(N.plant_ly, None) if all(N.plant_ly(i) in o for i in N.STATIONS) else station(N.controller_ly, N.DEFAULT_LY)
    nominal = {
        "heave": float(o.get(N.NOMINAL_MASS, N.DEFAULT_NOMINAL["mass"])),
        "pitch": float(o.get(N.NOMINAL_IY, N.DEFAULT_NOMINAL["Iy"])),
        "roll": float(o.get(N.NOMINAL_IX, N.DEFAULT_NOMINAL["Ix"])),
    }
    return Geometry(lx=lx, ly=ly, nominal=nominal,
                    ka=station(N.controller_ka, N.DEFAULT_KA), ca=station(N.controller_ca, N.DEFAULT_CA),
                    travel_limit=float(o.get(N.TRAVEL_LIMIT, N.DEFAULT_TRAVEL_LIMIT)),
                    rating=float(o.get(N.ACTUATOR_RATING, N.DEFAULT_ACTUATOR_RATING)),
                    body_mass=float(o.get(N.BODY_MASS, N.DEFAULT_NOMINAL["mass"])),
                    cancel_nominal=bool(o.get(N.CANCEL_NOMINAL, False)))


def applied_forces(rec: RunRecord) -> np.ndarray:
    """Actuator forces applied to the plant, samples x 4 (row k held over [t_k, t_k+1])."""
    return np.column_stack([rec.applied.get(N.actuator_force(i), np.zeros_like(rec.t)) for i in N.STATIONS])


def generalized(forces: np.ndarray, geo: Geometry) -> dict[str, np.ndarray]:
    """Rows of M * Fu: heave force, pitch moment, roll moment."""
    return {"heave": forces.sum(axis=1), "pitch": forces @ (-geo.lx), "roll": forces @ geo.ly}


def nominal_f(rec: RunRecord, geo: Geometry, c: str) -> np.ndarray:
    """f_q(x, v) of equations.md section 5 (only used when cancelNominal is on)."""
    ka, ca = geo.ka, geo.ca
    if c == "heave":
        return -(ka.sum() * rec[N.BODY_Z] + ca.sum() * rec[N.BODY_VZ]) / geo.nominal[c]
    lev = geo.lx if c == "pitch" else geo.ly
    x, v = (rec[N.BODY_PITCH], rec[N.BODY_PITCH_RATE]) if c == "pitch" else (rec[N.BODY_ROLL], rec[N.BODY_ROLL_RATE])
    return -((lev ** 2 * ka).sum() * x + (lev ** 2 * ca).sum() * v) / geo.nominal[c]


def true_disturbance(rec: RunRecord, geo: Geometry, feedthrough: bool) -> dict[str, np.ndarray]:
    """x'' - F(x, v) - beta * U_applied per channel (equations.md section 5).

    With direct feedthrough the acceleration re-read after the inputs of t_k were
    set belongs to the force applied from t_k; otherwise the acceleration output at
    t_k still belongs to the force held over the step that ended at t_k.
    """
    forces = applied_forces(rec)
    if not feedthrough:
        forces = np.vstack([forces[:1] * 0.0, forces[:-1]])
    u = generalized(forces, geo)
    out = {}
    for c in N.CHANNELS:
        name = N.CHANNEL_ACCELERATION[c]
        acc = rec.after_input.get(name) if feedthrough and name in rec.after_input else rec[name]
        f = nominal_f(rec, geo, c) if geo.cancel_nominal else 0.0
        out[c] = acc - f - u[c] / geo.nominal[c]
    return out


def static_loads(rec: RunRecord, geo: Geometry, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(nominal static tyre loads, extra static load of the overload per station)."""
    vals = [rec.once.get(N.tire_static_load(i)) for i in N.STATIONS]
    if any(v is None for v in vals):
        raise StudyError(f"the plant exposes no {N.tire_static_load(1)} (nominal static tyre load)")
    nominal = np.array(vals, dtype=float)
    # the overload r*m*g at (x_L, y_L), shared by the lever rule per axle and per side
    a, b = geo.lx.max(), -geo.lx.min()
    w = geo.ly.max()
    front = np.where(geo.lx > 0, (b + scenario.load_x) / (a + b), (a - scenario.load_x) / (a + b))
    side = np.where(geo.ly > 0, (w + scenario.load_y) / (2 * w), (w - scenario.load_y) / (2 * w))
    extra = scenario.load_ratio * geo.body_mass * N.GRAVITY * front * side
    return nominal, extra


def compute_metrics(rec: RunRecord, scenario: Scenario, feedthrough: bool) -> dict:
    geo = geometry(rec)
    t = rec.t
    fs = 1.0 / scenario.step
    m: dict[str, float] = {}
    m["rms_heave_acc"] = mt.rms(rec[N.BODY_AZ])
    m["rms_pitch_acc"] = mt.rms(rec[N.BODY_PITCH_ACC])
    m["rms_roll_acc"] = mt.rms(rec[N.BODY_ROLL_ACC])
    wk = mt.weight(rec[N.BODY_AZ], fs, mt.WK)
    m["wk_rms_heave_acc"] = mt.rms(wk)
    m["we_rms_pitch_acc"] = mt.weighted_rms(rec[N.BODY_PITCH_ACC], fs, mt.WE)
    m["we_rms_roll_acc"] = mt.weighted_rms(rec[N.BODY_ROLL_ACC], fs, mt.WE)
    m["vdv_heave"] = mt.vdv(wk, scenario.step)
    defl = np.column_stack([rec[N.deflection(i)] for i in N.STATIONS])
    m["max_deflection"] = mt.max_abs(defl)
    m["travel_usage"] = mt.travel_usage(defl, geo.travel_limit)
    nominal, extra = static_loads(rec, geo, scenario)
    on = (t >= scenario.load_time)[:, None]
    dyn = np.column_stack([rec[N.tire_force(i)] for i in N.STATIONS]) - on * extra[None, :]
    actual = nominal[None, :] + on * extra[None, :]
    ratios = np.sqrt(np.mean((dyn / actual) ** 2, axis=0))
    m["tyre_load_ratio"] = float(ratios.max())
    forces = applied_forces(rec)
    m["peak_actuator_force"] = mt.max_abs(forces)
    flags = [rec[n] for n in N.controller_flags() if rec.has(n)]
    m["saturated_fraction"] = mt.saturated_fraction(np.column_stack(flags)) if flags else math.nan
    ref = rec[N.channel("heave", "reference")]
    m["ride_height_error"] = mt.mean_over_last(t, rec[N.BODY_Z] - ref, scenario.window)
    m["mean_heave_last"] = mt.mean_over_last(t, rec[N.BODY_Z], scenario.window)
    m["mean_deflection_last"] = mt.mean_over_last(t, defl.mean(axis=1), scenario.window)
    for c in N.CHANNELS:
        m[f"{c}_network_incr_std"] = mt.increment_std(rec[N.channel(c, "network")])
        m[f"{c}_leso_incr_std"] = mt.increment_std(rec[N.channel(c, "leso")])
    truth = true_disturbance(rec, geo, feedthrough)
    m["heave_network_last"] = mt.mean_over_last(t, rec[N.channel("heave", "network")], scenario.window)
    m["heave_true_last"] = mt.mean_over_last(t, truth["heave"], scenario.window)
    finite = all(np.all(np.isfinite(v)) for v in rec.signals.values() if v.dtype.kind == "f")
    m["finite"] = float(finite)
    return m


METRICS = {
    # key: (label, unit, scale for display, format, short label for the printed table)
    "rms_heave_acc": ("RMS vertical acc.", "m/s2", 1.0, "{:.3f}", "z''"),
    "rms_pitch_acc": ("RMS pitch acc.", "rad/s2", 1.0, "{:.4f}", "pitch''"),
    "rms_roll_acc": ("RMS roll acc.", "rad/s2", 1.0, "{:.4f}", "roll''"),
    "wk_rms_heave_acc": ("Wk-weighted RMS vertical", "m/s2", 1.0, "{:.3f}", "Wk z''"),
    "we_rms_pitch_acc": ("We-weighted RMS pitch", "rad/s2", 1.0, "{:.4f}", "We pitch''"),
    "we_rms_roll_acc": ("We-weighted RMS roll", "rad/s2", 1.0, "{:.4f}", "We roll''"),
    "vdv_heave": ("VDV vertical (Wk)", "m/s1.75", 1.0, "{:.3f}", "VDV"),
    "max_deflection": ("max |deflection|", "mm", 1e3, "{:.1f}", "defl"),
    "travel_usage": ("travel used", "% of 0.12 m", 100.0, "{:.0f}", "travel"),
    "tyre_load_ratio": ("RMS dyn. tyre load", "% of static", 100.0, "{:.1f}", "tyre"),
    "peak_actuator_force": ("peak actuator force", "kN", 1e-3, "{:.1f}", "peak F"),
    "saturated_fraction": ("time saturated", "%", 100.0, "{:.1f}", "sat"),
    "ride_height_error": ("ride-height error", "mm", 1e3, "{:+.2f}", "ride err"),
}


@dataclass
class Task:
    index: int
    strategy: Strategy
    seed: int
    keep_record: bool


@dataclass
class Outcome:
    task: Task
    metrics: dict | None
    record: RunRecord | None
    error: str | None
    elapsed: float


_WORKER: dict = {}


def _worker_init(dist: str, workdir: str):
    _WORKER["ctx"] = make_context(Path(dist), Path(workdir))


def _execute(ctx: Context, scenario: Scenario, task: Task) -> Outcome:
    try:
        rec = simulate(ctx.plant, ctx.controller, run_spec(ctx, scenario, task.strategy, task.seed))
    except StudyError as exc:
        return Outcome(task, None, None, str(exc), 0.0)
    m = compute_metrics(rec, scenario, ctx.feedthrough)
    return Outcome(task, m, rec if task.keep_record else None, None, rec.elapsed)


def _worker_run(scenario: Scenario, task: Task) -> Outcome:
    return _execute(_WORKER["ctx"], scenario, task)


def run_tasks(dist: Path, workdir: Path, scenario: Scenario, tasks: list[Task], jobs: int, progress) -> list[Outcome]:
    """Run every task (in parallel when jobs > 1), reporting each as it ends."""
    outcomes: list[Outcome] = []
    if jobs <= 1 or len(tasks) <= 1:
        ctx = make_context(dist, workdir)
        for task in tasks:
            out = _execute(ctx, scenario, task)
            progress(out, len(outcomes) + 1, len(tasks))
            outcomes.append(out)
        return outcomes
    make_context(dist, workdir)  # extract once and fail early, in this process
    with ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init, initargs=(str(dist), str(workdir))) as pool:
        futures = [pool.submit(_worker_run, scenario, task) for task in tasks]
        for fut in as_completed(futures):
            out = fut.result()
            progress(out, len(outcomes) + 1, len(tasks))
            outcomes.append(out)
    outcomes.sort(key=lambda o: o.task.index)
    return outcomes


# ------------------------------------------------------------------- the study

@dataclass
class SweepPoint:
    scale: float
    strategy: Strategy
    ride_errors: list  # per seed (m), NaN where the run failed
    rms: dict  # channel -> list per seed
    failed: int

    @property
    def worst(self) -> float:
        e = np.abs(np.array(self.ride_errors, dtype=float))
        return float(np.max(e)) if e.size and not np.any(np.isnan(e)) else math.inf


@dataclass
class StudyResult:
    scenario: Scenario
    seeds: list[int]
    strategies: dict  # key -> Strategy (in table order)
    metrics: dict  # key -> list of metric dicts (per seed)
    records: dict  # key -> RunRecord of the first seed
    sweep: list[SweepPoint]
    tolerance: float
    tolerance_rule: str
    matched: str | None  # key of the matched CBC in strategies, or None
    feedthrough: bool
    errors: list[str] = field(default_factory=list)
    wall_time: float = 0.0
    n_runs: int = 0
    #: (path, fmiVersion) of the plant and the controller
    fmus: list = field(default_factory=list)


def run_study(dist: Path, scenario: Scenario, seeds: list[int], keys: list[str], sweep_scales, jobs: int,
              ride_tolerance: float | None, progress, workdir: Path | None = None) -> StudyResult:
    import time

    t0 = time.perf_counter()
    own_tmp = None
    if workdir is None:
        own_tmp = tempfile.TemporaryDirectory(prefix="cfabc-study-")
        workdir = Path(own_tmp.name)
    try:
        ctx = make_context(dist, workdir)
        eq = equal_gains(ctx.controller)
        catalogue = strategies(eq)
        chosen = {k: catalogue[k] for k in keys}
        sweep_points = [sweep_strategy(eq, s) for s in sweep_scales] if sweep_scales else []
        tasks: list[Task] = []
        seen: dict = {}
        wanted: list[Strategy] = list(chosen.values()) + sweep_points
        for strat in wanted:
            for j, seed in enumerate(seeds):
                key = (strat.cache_key, seed)
                if key in seen:
                    continue
                seen[key] = len(tasks)
                tasks.append(Task(len(tasks), strat, seed, keep_record=(j == 0)))
        outcomes = run_tasks(dist, workdir, scenario, tasks, jobs, progress)
    finally:
        if own_tmp is not None:
            own_tmp.cleanup()

    by_key = {(o.task.strategy.cache_key, o.task.seed): o for o in outcomes}
    errors = [o.error for o in outcomes if o.error]

    def collect(strat: Strategy):
        ms, rec = [], None
        for j, seed in enumerate(seeds):
            o = by_key[(strat.cache_key, seed)]
            ms.append(o.metrics)
            if j == 0:
                rec = o.record
        return ms, rec

    table_strats: dict[str, Strategy] = {}
    all_metrics: dict[str, list] = {}
    records: dict[str, RunRecord] = {}
    for k, strat in chosen.items():
        ms, rec = collect(strat)
        if any(m is None for m in ms):
            failed = [o.error for o in outcomes if o.task.strategy.key == k and o.error]
            raise StudyError(failed[0] if failed else f"{k}: run failed")
        table_strats[k], all_metrics[k], records[k] = strat, ms, rec

    # fair protocol: the lowest CBC gain scale that holds ride height as well as CFABC
    sweep: list[SweepPoint] = []
    for scale, strat in zip(sweep_scales or (), sweep_points):
        ms, _ = collect(strat)
        sweep.append(SweepPoint(
            scale=scale, strategy=strat,
            ride_errors=[m["ride_height_error"] if m else math.nan for m in ms],
            rms={c: [m[f"rms_{c}_acc"] if m else math.nan for m in ms] for c in N.CHANNELS},
            failed=sum(m is None for m in ms)))
    matched = None
    tolerance, rule = math.nan, "no sweep"
    if sweep and "cfabc" in all_metrics:
        worst_cfabc = max(abs(m["ride_height_error"]) for m in all_metrics["cfabc"])
        if ride_tolerance is not None:
            tolerance = ride_tolerance
            rule = f"the given tolerance {ride_tolerance * 1e3:g} mm (CFABC's worst seed: {worst_cfabc * 1e3:.2f} mm)"
        else:
            tolerance = max(worst_cfabc, 1e-3)
            rule = (f"CFABC's worst-seed ride-height error {worst_cfabc * 1e3:.2f} mm, "
                    f"but not below 1 mm, i.e. {tolerance * 1e3:.2f} mm")
        for sp in sweep:
            if sp.failed == 0 and sp.worst <= tolerance:
                strat = replace(sp.strategy, key="cbc-matched",
                                label=f"CBC, matched ride height ({_fmt_gains(sp.strategy.cbc_gains)})",
                                short=f"CBC matched {_short_gains(sp.strategy.cbc_gains)}")
                ms, rec = collect(sp.strategy)
                # insert before CFABC in the table order
                order = list(table_strats.items())
                pos = next((i for i, (k, _) in enumerate(order) if k.startswith("cfabc")), len(order))
                order.insert(pos, ("cbc-matched", strat))
                table_strats = dict(order)
                all_metrics["cbc-matched"], records["cbc-matched"] = ms, rec
                matched = "cbc-matched"
                break
    elif sweep:
        rule = "no CFABC run to compare with"
    return StudyResult(scenario=scenario, seeds=list(seeds), strategies=table_strats, metrics=all_metrics,
                       records=records, sweep=sweep, tolerance=tolerance, tolerance_rule=rule, matched=matched,
                       feedthrough=ctx.feedthrough, errors=errors, wall_time=time.perf_counter() - t0,
                       n_runs=len(outcomes),
                       fmus=[(f.path, f.md.fmiVersion) for f in (ctx.plant, ctx.controller)])


def summary(values: list[float]) -> tuple[float, float]:
    a = np.array(values, dtype=float)
    if a.size == 0:
        return math.nan, math.nan
    return float(np.mean(a)), float(np.std(a, ddof=1)) if a.size > 1 else 0.0


def reductions(result: StudyResult, of: str, against: str) -> dict[str, tuple[float, float]]:
    """Per-seed reductions of RMS accelerations of ``of`` against ``against`` (mean, std in %)."""
    out = {}
    for c in N.CHANNELS:
        k = f"rms_{c}_acc"
        vals = [mt.reduction_percent(b[k], a[k]) for a, b in zip(result.metrics[of], result.metrics[against])]
        out[c] = summary(vals)
    return out


def default_jobs() -> int:
    return max(1, min(os.cpu_count() or 1, 4))
