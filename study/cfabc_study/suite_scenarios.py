"""Scenario files of the suite: loading, checking and their plant start values.

A scenario is one small TOML (or JSON) file in ``scenarios/`` with three tables:

``[scenario]``
    ``name`` (the file's stem), ``title``, ``group`` (``paper``, ``random-road``,
    ``discrete-event`` or ``load-event``), ``duration`` and ``step`` in s.
``[road]``
    ``source = "iso8608"``: the plant's seeded random road (``road.source`` = 0) with
    ``speed_kmh``, ``class`` (A-H), ``class_bounds`` (the class's Gq(n0) bounds of ISO
    8608, which the loader checks against the standard), ``gq`` (inside the bounds),
    ``n0``, ``nc``, ``correlation``, ``noise_intensity`` and ``seed``.
    ``source = "event"``: the plant's built-in profile (``road.source`` = 2) on a level
    road with ``speed_kmh``, ``event`` (``bump`` with ``height`` or ``pothole`` with
    ``depth``, m), ``shape = "half-sine"``, ``length`` and ``start`` (m) and ``side``
    (``both``, ``right`` or ``left``).
``[load]``
    ``ratio``, ``time`` (s), ``x``, ``y`` (m): the plant's ``load.*``.

Every key is required and no other is allowed, so a typo is an error rather than a
silently ignored setting. Errors are :class:`ScenarioError`, one line naming the file
and the key.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: ISO 8608 road classes: Gq(n0) lower and upper bound in m^3 (n0 = 0.1 1/m). Class A
#: has no lower bound and class H no upper one in the standard.
ISO8608_BOUNDS: dict[str, tuple[float, float]] = {
    "A": (0.0, 32e-6), "B": (32e-6, 128e-6), "C": (128e-6, 512e-6), "D": (512e-6, 2048e-6),
    "E": (2048e-6, 8192e-6), "F": (8192e-6, 32768e-6), "G": (32768e-6, 131072e-6), "H": (131072e-6, math.inf),
}
GROUPS = ("paper", "random-road", "discrete-event", "load-event")
SIDES = {"both": 0, "right": 1, "left": 2}
EVENTS = ("bump", "pothole")
SHAPES = ("half-sine",)
NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9-]*$")
SUFFIXES = (".toml", ".json")

ROAD_SOURCE_GENERATOR = 0
ROAD_SOURCE_PROFILE = 2


class ScenarioError(Exception):
    """A scenario file that cannot be used; the message is one line naming file and key."""


@dataclass(frozen=True)
class Load:
    ratio: float
    time: float
    x: float
    y: float


@dataclass(frozen=True)
class RandomRoad:
    speed_kmh: float
    road_class: str
    class_bounds: tuple[float, float]
    gq: float
    n0: float
    nc: float
    correlation: float
    noise_intensity: float
    seed: int

    source = "iso8608"


@dataclass(frozen=True)
class EventRoad:
    speed_kmh: float
    event: str
    shape: str
    #: m, positive for a bump, negative for a pothole (the plant's road.profile.height)
    height: float
    length: float
    start: float
    side: str

    source = "event"


@dataclass(frozen=True)
class Scenario:
    name: str
    title: str
    group: str
    duration: float
    step: float
    road: RandomRoad | EventRoad
    load: Load
    path: Path | None = field(default=None, compare=False)

    @property
    def seeded(self) -> bool:
        """True when the road is random, so that the seed matters."""
        return isinstance(self.road, RandomRoad)

    @property
    def speed(self) -> float:
        """m/s."""
        return self.road.speed_kmh / 3.6

    def plant_values(self, seed: int | None = None) -> dict[str, float | int]:
        """The plant's start values of this scenario (``seed`` replaces the file's)."""
        r = self.road
        values: dict[str, float | int] = {
            "load.ratio": self.load.ratio, "load.time": self.load.time,
            "load.x": self.load.x, "load.y": self.load.y, "road.speed": self.speed,
        }
        if isinstance(r, RandomRoad):
            values.update({
                "road.source": ROAD_SOURCE_GENERATOR, "road.seed": int(r.seed if seed is None else seed),
                "road.Gq": r.gq, "road.n0": r.n0, "road.nc": r.nc, "road.correlation": r.correlation,
                "road.noiseIntensity": r.noise_intensity,
            })
        else:
            values.update({
                "road.source": ROAD_SOURCE_PROFILE, "road.profile.start": r.start,
                "road.profile.length": r.length, "road.profile.height": r.height,
                "road.profile.side": SIDES[r.side],
            })
        return values

    def describe_road(self) -> str:
        r = self.road
        if isinstance(r, RandomRoad):
            lo, hi = r.class_bounds
            return (f"ISO 8608 class {r.road_class} (Gq(n0) {lo * 1e6:g}..{hi * 1e6:g}e-6 m3), "
                    f"Gq = {r.gq * 1e6:g}e-6 m3, {r.speed_kmh:g} km/h")
        size = f"{abs(r.height) * 100:g} cm {'high' if r.event == 'bump' else 'deep'}"
        where = "both tracks" if r.side == "both" else f"{r.side} side"
        return (f"{r.shape} {r.event}, {size}, {r.length:g} m long, {where}, at {r.start:g} m, "
                f"{r.speed_kmh:g} km/h")

    def describe_load(self) -> str:
        ld = self.load
        if ld.ratio == 0:
            return "nominal"
        where = "" if ld.x == 0 and ld.y == 0 else f" at x = {ld.x:g} m, y = {ld.y:g} m"
        return f"{ld.ratio:+.0%} from t = {ld.time:g} s{where}"


# --------------------------------------------------------------------------- checking

class _Table:
    """One table of a scenario file: typed access that records which keys were read."""

    def __init__(self, source: str, prefix: str, data: Any):
        if not isinstance(data, dict):
            raise ScenarioError(f"{source}: [{prefix}] must be a table")
        self.source, self.prefix, self.data, self.used = source, prefix, data, set()

    def fail(self, key: str, reason: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {self.prefix}.{key}: {reason}")

    def raw(self, key: str) -> Any:
        if key not in self.data:
            raise self.fail(key, "missing")
        self.used.add(key)
        return self.data[key]

    def has(self, key: str) -> bool:
        return key in self.data

    def number(self, key: str, lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False,
               hi_open: bool = False) -> float:
        v = self.raw(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(key, f"must be a number, not {json.dumps(v, default=str)}")
        v = float(v)
        below = v <= lo if lo_open else v < lo
        above = v >= hi if hi_open else v > hi
        if not math.isfinite(v) or below or above:
            span = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
            raise self.fail(key, f"{v:g} is not in {span}")
        return v

    def integer(self, key: str, lo: int, hi: int) -> int:
        v = self.raw(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, f"must be a whole number, not {json.dumps(v, default=str)}")
        if not lo <= v <= hi:
            raise self.fail(key, f"{v} is not in [{lo}, {hi}]")
        return v

    def text(self, key: str, choices: Iterable[str] | None = None) -> str:
        v = self.raw(key)
        if not isinstance(v, str) or not v.strip():
            raise self.fail(key, f"must be a non-empty string, not {json.dumps(v, default=str)}")
        if choices is not None and v not in choices:
            raise self.fail(key, f"'{v}' is not one of {', '.join(choices)}")
        return v

    def done(self) -> None:
        """Refuses keys nobody read: a misspelt key would otherwise be ignored."""
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise self.fail(extra[0], "unknown key" + (f" (also {', '.join(extra[1:])})" if extra[1:] else ""))


def _read(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read: {exc}") from None
    try:
        data = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{path}: not valid JSON: {exc.msg} (line {exc.lineno})") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: the top level must be a table with [scenario], [road] and [load]")
    return data


def _road(t: _Table) -> RandomRoad | EventRoad:
    source = t.text("source", ("iso8608", "event"))
    speed = t.number("speed_kmh", 0.0, 300.0, lo_open=True)
    if source == "iso8608":
        cls = t.text("class", tuple(ISO8608_BOUNDS))
        bounds = t.raw("class_bounds")
        if (not isinstance(bounds, list) or len(bounds) != 2
                or any(isinstance(b, bool) or not isinstance(b, (int, float)) for b in bounds)):
            raise t.fail("class_bounds", "must be [lower, upper] in m3")
        lo, hi = (float(b) for b in bounds)
        want = ISO8608_BOUNDS[cls]
        if not all(math.isclose(a, b, rel_tol=1e-9) or a == b for a, b in zip((lo, hi), want)):
            raise t.fail("class_bounds", f"[{lo:g}, {hi:g}] are not the ISO 8608 bounds of class {cls} "
                         f"[{want[0]:g}, {want[1]:g}]")
        gq = t.number("gq", 0.0)
        if not lo <= gq <= hi:
            raise t.fail("gq", f"{gq:g} m3 is outside class {cls} [{lo:g}, {hi:g}]")
        road = RandomRoad(
            speed_kmh=speed, road_class=cls, class_bounds=(lo, hi), gq=gq,
            n0=t.number("n0", 0.0, lo_open=True), nc=t.number("nc", 0.0),
            correlation=t.number("correlation", -1.0, 1.0), noise_intensity=t.number("noise_intensity", 0.0),
            seed=t.integer("seed", 0, 2**31 - 1))
    else:
        event = t.text("event", EVENTS)
        size_key, other = ("height", "depth") if event == "bump" else ("depth", "height")
        if t.has(other):
            raise t.fail(other, f"a {event} has a {size_key}, not a {other}")
        size = t.number(size_key, 0.0, 1.0, lo_open=True)
        road = EventRoad(
            speed_kmh=speed, event=event, shape=t.text("shape", SHAPES),
            height=size if event == "bump" else -size,
            length=t.number("length", 0.0, 100.0, lo_open=True), start=t.number("start", 0.0, 1e4),
            side=t.text("side", tuple(SIDES)))
    t.done()
    return road


def load_scenario(path: str | Path) -> Scenario:
    """Reads and checks one scenario file; raises ScenarioError (one line) if it is unusable."""
    path = Path(path)
    if path.suffix not in SUFFIXES:
        raise ScenarioError(f"{path}: a scenario file ends in .toml or .json")
    data = _read(path)
    source = str(path)
    extra = sorted(set(data) - {"scenario", "road", "load"})
    if extra:
        raise ScenarioError(f"{source}: unknown table [{extra[0]}] (a scenario has [scenario], [road], [load])")
    for key in ("scenario", "road", "load"):
        if key not in data:
            raise ScenarioError(f"{source}: missing table [{key}]")
    s = _Table(source, "scenario", data["scenario"])
    name = s.text("name")
    if not NAME_PATTERN.match(name):
        raise s.fail("name", f"'{name}' must be lower case letters, digits and dashes")
    if name != path.stem:
        raise s.fail("name", f"'{name}' must equal the file name '{path.stem}'")
    title, group = s.text("title"), s.text("group", GROUPS)
    duration = s.number("duration", 0.0, 3600.0, lo_open=True)
    step = s.number("step", 0.0, 1.0, lo_open=True)
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > 1e-9 * duration:
        raise s.fail("duration", f"{duration:g} s is not a whole number of steps of {step:g} s")
    s.done()
    road = _road(_Table(source, "road", data["road"]))
    ld = _Table(source, "load", data["load"])
    # (1 + ratio) times the mass must stay positive; beyond doubling the model's tyres and
    # suspension are far outside what parameters.md was built for.
    load = Load(ratio=ld.number("ratio", -1.0, 1.0, lo_open=True), time=ld.number("time", 0.0),
                x=ld.number("x", -10.0, 10.0), y=ld.number("y", -10.0, 10.0))
    ld.done()
    if load.time >= duration and load.ratio != 0:
        raise ld.fail("time", f"{load.time:g} s is not before the end of the run ({duration:g} s)")
    return Scenario(name=name, title=title, group=group, duration=duration, step=step, road=road, load=load,
                    path=path)


def scenario_files(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise ScenarioError(f"scenario folder not found: {folder}")
    return sorted(p for p in folder.iterdir() if p.suffix in SUFFIXES and p.is_file())


def load_folder(folder: Path) -> list[Scenario]:
    """Every scenario of ``folder`` in group order, then by name."""
    files = scenario_files(folder)
    if not files:
        raise ScenarioError(f"no scenario files (*.toml, *.json) in {folder}")
    scenarios = [load_scenario(p) for p in files]
    seen: dict[str, Path] = {}
    for sc in scenarios:
        if sc.name in seen:
            raise ScenarioError(f"{sc.path}: scenario '{sc.name}' is also defined in {seen[sc.name]}")
        seen[sc.name] = sc.path
    return sorted(scenarios, key=sort_key)


def sort_key(sc: Scenario) -> tuple:
    r = sc.road
    if isinstance(r, RandomRoad):
        detail = (r.road_class, r.speed_kmh, sc.load.ratio)
    else:
        detail = (r.event, r.side, r.speed_kmh, 0.0)
    return (GROUPS.index(sc.group), detail, sc.name)


def select(scenarios: list[Scenario], names: list[str] | None) -> list[Scenario]:
    """The scenarios named (a name, or a group name for all of its scenarios), in suite order."""
    if not names:
        return scenarios
    by_name = {s.name: s for s in scenarios}
    chosen: set[str] = set()
    for n in names:
        if n in by_name:
            chosen.add(n)
        elif n in GROUPS:
            chosen |= {s.name for s in scenarios if s.group == n}
        else:
            raise ScenarioError(f"unknown scenario '{n}' (see the files in the scenario folder, or a group: "
                                f"{', '.join(GROUPS)})")
    return [s for s in scenarios if s.name in chosen]
