"""Scenario files: one closed-loop experiment as YAML (``config/scenarios/*.yaml``).

A scenario fixes everything an episode needs except the dynamics model: robot, task, start
states, goal or reference, friction field / wind / mass, step limit, success criterion, seeds
and the planner's params file (the same ``config/mppi_<preset>.yaml`` the ROS planner node
loads). Example (Table 1, goal reaching on the radial field)::

    name: table1_goal_radial
    robot: diffdrive
    task: goal                      # goal | path | hover | circle | msd_goal
    planner: ../mppi_diffdrive_goal.yaml
    goal: [0.0, 0.0]                # m
    starts: {generator: boundary}   # x = ±1 m (side by seed parity), y ~ U[-0.8, 0.8] m,
                                    # heading ~ U[-π, π)
    field: {name: radial}           # any make_field name + its options, or
                                    # {per_seed: [{name: quadrants}, ...]} (seed s: s mod n),
                                    # or {name: regions, default: 0,
                                    #     regions: [{rect: [...], t: 1}, {circle: [...], t: 0}]}
    step_limit: 150                 # control steps, warm-up included
    success: {tolerance_m: 0.01}
    seeds: {first: 0, count: 50}    # or an explicit list

Start generators: ``explicit`` (``states: [[...], ...]``, seed s takes entry s mod n),
``boundary`` (diff-drive), ``stadium`` (the path's start perturbed by U(±position_jitter_m)
and U(±heading_jitter_rad)), ``cube_vertices`` (quadrotor, ``edge_m``, seed s → vertex s mod 8)
and ``uniform`` (``low`` / ``high`` per state component). Random draws come from a generator
seeded with (seed, :data:`START_STREAM`), so a seed gives the same start for every model.

A malformed file raises :class:`ScenarioError` naming the file, the key and what was expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from adnode_ros.control.mppi import NODE_NAME, MPPISettings
from adnode_ros.control.paths import (
    CircleReference,
    HoverReference,
    PolylinePath,
    stadium_path,
    waypoint_path,
)
from adnode_ros.eval.scenario_keys import KeyReader, ScenarioError, check_value
from adnode_ros.robots.registry import ROBOT_NAMES, get_robot
from adnode_ros.settings import (
    SettingsError,
    from_ros_params_file,
    package_config_dir,
    read_yaml,
)
from adnode_ros.sim.base import Simulator, make_simulator
from adnode_ros.sim.friction_fields import FIELD_NAMES, FrictionField, make_field
from adnode_ros.sim.region_fields import Region, RegionField
from adnode_ros.sim.wind_fields import FAN_NOISE_AXES, WIND_NAMES, WindField, make_wind

#: Tasks and the robot each one runs on.
TASK_ROBOTS = {"goal": "diffdrive", "path": "diffdrive", "hover": "quadrotor",
               "circle": "quadrotor", "msd_goal": "msd"}
#: Start generators and the robot each one is for (None: any robot).
START_GENERATORS = {"explicit": None, "uniform": None, "boundary": "diffdrive",
                    "stadium": "diffdrive", "cube_vertices": "quadrotor"}
#: Second word of the start-state generator's seed (the warm-up stream uses another).
START_STREAM = 0x5747
#: Default step limits (control steps): goal 150 (6 s), quadrotor 5 s, msd 400
#: (docs/architecture.md);
#: the path default is 2·L / (v_ref·dt) (:meth:`Scenario.default_path_limit`).
DEFAULT_STEP_LIMITS = {"goal": 150, "hover": 250, "circle": 250, "msd_goal": 400}
#: Default success criteria (docs/architecture.md "Task geometry").
GOAL_TOLERANCE_M = 0.01
MSD_POSITION_TOLERANCE_M = 0.01
MSD_VELOCITY_TOLERANCE_M_S = 0.01
FAIL_RMSE_M = 1.0  # an unfinished lap enters the statistics as this RMSE
QUAD_WINDOW_S = 1.0  # hover: RMSE over the last second; circle: after the first second
#: Generator defaults.
BOUNDARY_X = 1.0  # m, |x| of the left / right arena boundary
BOUNDARY_Y_RANGE = (-0.8, 0.8)  # m
STADIUM_POSITION_JITTER = 0.05  # m
STADIUM_HEADING_JITTER = 0.3  # rad
CUBE_EDGE = 0.4  # m
LEVEL_AT_REST = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)  # v [3], q [w, x, y, z]
PACKAGE_CONFIG = Path(__file__).resolve().parents[2] / "config"


@dataclass(frozen=True)
class FieldSpec:
    """A friction field or wind by name with its constructor options."""

    name: str
    options: dict[str, Any] = field(default_factory=dict)
    regions: tuple[Region, ...] = ()


@dataclass(frozen=True)
class Scenario:
    """One closed-loop experiment (module docstring). Lengths in m, angles in rad."""

    name: str
    robot: str
    task: str
    planner_file: Path
    settings: MPPISettings
    starts: str
    start_options: dict[str, Any]
    seeds: tuple[int, ...]
    step_limit: int
    source: str = "scenario"
    description: str = ""
    goal: tuple[float, ...] = ()
    reference: dict[str, Any] = field(default_factory=dict)
    fields: tuple[FieldSpec, ...] = ()
    wind: FieldSpec | None = None
    adaptation_wind: FieldSpec | None = None   # online rows adapt in it (default: ``wind``)
    mass: dict[str, Any] = field(default_factory=dict)
    tolerance_m: float = GOAL_TOLERANCE_M
    velocity_tolerance_m_s: float = MSD_VELOCITY_TOLERANCE_M_S
    fail_rmse_m: float = FAIL_RMSE_M
    window_s: float = QUAD_WINDOW_S

    # -- what an episode needs ------------------------------------------------------------
    @property
    def warmup_steps(self) -> int:
        """Warm-up steps of an episode: the robot's history length M (the latent core's gate:
        a model plans once M pairs precede the step)."""
        return get_robot(self.robot).history_len

    def simulator(self, seed: int | None = None) -> Simulator:
        """The simulator of this scenario, the one factory the evaluation and the benchmarks
        build from: the diff-drive on the friction field of ``seed`` (default the first
        seed; an episode sets the field of its own seed), the quadrotor in the wind field, the
        mass-spring-damper with the scenario's mass. The Sphero's layouts are Table 4's
        (eval/sphero_loop.py passes its simulator)."""
        if self.robot == "diffdrive":
            return make_simulator("diffdrive", field=self.friction_field(
                self.seeds[0] if seed is None else seed))
        if self.robot == "quadrotor":
            return make_simulator("quadrotor", wind=self.wind_field(), wind_x=0.0)
        if self.robot == "msd":
            return make_simulator("msd", **self.mass)
        raise ValueError(f"{self.source}: no simulator for a {self.robot} scenario here; pass "
                         "one (Table 4's layouts: eval/sphero_loop.py)")

    def seeds_for(self, runs: int | None = None) -> tuple[int, ...]:
        """The first ``runs`` seeds; beyond the listed ones the count continues
        (docs/architecture.md)."""
        if runs is None:
            return self.seeds
        if runs < 1:
            raise ValueError(f"runs must be >= 1, got {runs}")
        extra = tuple(range(max(self.seeds) + 1, max(self.seeds) + 1 + runs - len(self.seeds)))
        return (self.seeds + extra)[:runs]

    def path(self) -> PolylinePath:
        """The reference path of a ``path`` task."""
        if self.reference.get("type") == "stadium":
            return stadium_path()
        return waypoint_path(self.reference["points"], closed=self.reference["closed"])

    def position_reference(self) -> CircleReference | HoverReference:
        """p_ref(t) of a quadrotor task (``hover``: the goal; ``circle``: the circle)."""
        if self.task == "hover":
            return HoverReference(self.goal)
        r = self.reference
        return CircleReference(r["radius"], r["period_s"], r["centre"])

    def friction_field(self, seed: int) -> FrictionField:
        """The diff-drive friction field of episode ``seed`` (layout ``seed mod n``)."""
        return build_field(self.fields[seed % len(self.fields)])

    def wind_field(self) -> WindField:
        return make_wind(self.wind.name, **self.wind.options)

    def start_state(self, seed: int) -> np.ndarray:
        """The episode's initial state [nx] (a diff-drive pose [3] is padded with rest)."""
        spec = get_robot(self.robot)
        opts = self.start_options
        rng = np.random.default_rng([seed, START_STREAM])
        if self.starts == "explicit":
            state = np.asarray(opts["states"][seed % len(opts["states"])], dtype=float)
        elif self.starts == "uniform":
            state = rng.uniform(opts["low"], opts["high"])
        elif self.starts == "boundary":
            side = -1.0 if seed % 2 == 0 else 1.0
            state = np.array([side * opts["x"], rng.uniform(*opts["y_range"]),
                              rng.uniform(-math.pi, math.pi)])
        elif self.starts == "stadium":
            path = self.path()
            xy = path.point_at(np.array(0.0)) + rng.uniform(
                -opts["position_jitter_m"], opts["position_jitter_m"], 2)
            heading = float(path.heading_at(np.array(0.0))) + rng.uniform(
                -opts["heading_jitter_rad"], opts["heading_jitter_rad"])
            state = np.array([xy[0], xy[1], heading])
        else:  # cube_vertices
            vertex = seed % 8
            corner = np.array([(vertex >> axis) & 1 for axis in range(3)], dtype=float)
            position = np.asarray(opts["centre"]) + opts["edge_m"] * (corner - 0.5)
            state = np.concatenate([position, LEVEL_AT_REST])
        if self.robot == "diffdrive" and state.shape == (3,):
            state = np.concatenate([state, np.zeros(3)])
        if state.shape != (spec.nx,):
            raise ValueError(f"{self.source}: start state needs {spec.nx} values "
                             f"{spec.state_labels}, got {state.tolist()}")
        return state

    @staticmethod
    def default_path_limit(path: PolylinePath, settings: MPPISettings) -> int:
        """2·L / (v_ref·dt) control steps (about 750 for the stadium at 0.3 m/s)."""
        return math.ceil(2.0 * path.length / (settings.path_critic.path_speed * get_robot("diffdrive").dt))


def build_field(spec: FieldSpec) -> FrictionField:
    """The friction field a :class:`FieldSpec` names."""
    if spec.name == "regions":
        return RegionField(spec.regions, **spec.options)
    return make_field(spec.name, **spec.options)


def resolve_planner_file(name: str, scenario_dir: Path) -> Path:
    """``name`` relative to the scenario's folder, else in the package's ``config/``."""
    path = Path(name)
    if path.is_absolute():
        return path
    local = scenario_dir / path
    return local if local.exists() else PACKAGE_CONFIG / path.name


def _read_field(r: KeyReader) -> FieldSpec:
    """``{name: ..., <options>}`` for a friction field (``regions`` with its region list)."""
    names = (*FIELD_NAMES, "regions")
    kind = r.choice("name", names)
    regions: tuple[Region, ...] = ()
    if kind == "regions":
        items = r.raw("regions", expected="a list of {rect: [...], t: ...} / {circle: ...}")
        if not isinstance(items, list) or not items:
            raise r.error("regions", "a non-empty list of regions", items)
        parsed = []
        for i, item in enumerate(items):
            rr = KeyReader(r.source, item, f"{r.prefix}regions[{i}].")
            shape = next((s for s in ("rect", "circle") if rr.has(s)), None)
            if shape is None:
                raise rr.error("", "a region with a 'rect' or a 'circle' key", item)
            bounds = rr.vector(shape)
            t = rr.number("t")
            rr.finish()
            parsed.append(check_value(rr, shape, f"a valid {shape}", Region, shape, bounds, t))
        regions = tuple(parsed)
    options = {k: v for k, v in r.mapping.items() if k not in ("name", "regions")}
    r.used.update(options)
    spec = FieldSpec(kind, options, regions)
    check_value(r, "", f"options of friction field {kind!r}", lambda: build_field(spec))
    return spec


#: The keys each quadrotor wind takes in a scenario (README "Scenarios"): "number" (N, s or
#: 1/s as the key says), "vector" ([x, y, z]), "integer", "number_or_null", "fan_noise_axes"
#: (fan | xyz: the fan's noise along its direction, the default, or on all three axes).
WIND_KEYS: dict[str, dict[str, str]] = {
    "constant": {"d_x": "number_or_null", "force": "vector"},
    "sinusoidal": {"mean": "number", "amplitude": "number", "period": "positive",
                   "hold_steps": "integer", "direction": "vector"},
    "fan": {"noise": "number", "direction": "vector", "position": "vector",
            "noise_axes": "fan_noise_axes"},
    "piecewise": {"direction": "vector"},
    "gust": {"force": "vector", "start_s": "number", "duration_s": "positive"},
    "step": {"before": "vector", "after": "vector", "at_s": "number"},
}
#: Keys a wind must have.
WIND_REQUIRED = {"gust": ("force", "start_s", "duration_s"), "step": ("before", "after", "at_s")}


def _read_wind(w: KeyReader) -> FieldSpec:
    """``{name: ..., <options>}`` of a quadrotor wind: each key checked by its kind
    (:data:`WIND_KEYS`), unknown ones refused; the options are kept as written (the online
    experiment names its adaptation scenario after them)."""
    name = w.choice("name", WIND_NAMES)
    known = WIND_KEYS[name]
    unknown = sorted(k for k in w.mapping if k != "name" and k not in known)
    if unknown:
        raise ScenarioError(f"{w.source}: unknown key(s) "
                            f"{', '.join(repr(w.key(k)) for k in unknown)} for wind {name!r}; "
                            f"it takes {', '.join(known)}")
    for key in WIND_REQUIRED.get(name, ()):
        w.raw(key, expected=f"the gust's {key}")
    for key, kind in known.items():
        if not w.has(key):
            continue
        if kind == "vector":
            w.vector(key, 3)
        elif kind == "integer":
            w.integer(key, minimum=1)
        elif kind == "positive":
            w.number(key, positive=True)
        elif kind == "number_or_null" and w.mapping[key] is None:
            w.used.add(key)
        elif kind == "fan_noise_axes":
            w.choice(key, FAN_NOISE_AXES)
        else:
            w.number(key)
    options = {k: v for k, v in w.mapping.items() if k != "name"}
    w.finish()
    check_value(w, "", f"options of wind {name!r}", lambda: make_wind(name, **options))
    return FieldSpec(name, options)


def _read_reference(r: KeyReader, task: str) -> dict[str, Any]:
    """``path`` (diff-drive: stadium | waypoints) or ``circle`` (quadrotor) reference."""
    if task == "circle":
        ref = r.sub("reference", {})
        out = {"type": ref.choice("type", ("circle",), "circle"),
               "radius": ref.number("radius", 0.5, positive=True),
               "period_s": ref.number("period_s", 5.0, positive=True),
               "centre": ref.vector("centre", 3, (0.0, 0.0, 0.0))}
    else:
        ref = r.sub("reference")
        kind = ref.choice("type", ("stadium", "waypoints"))
        out = {"type": kind}
        if kind == "waypoints":
            out["points"] = ref.matrix("points", 2)
            out["closed"] = ref.boolean("closed", False)
            check_value(ref, "points", "at least 2 distinct waypoints",
                 lambda: waypoint_path(out["points"], out["closed"]))
    ref.finish()
    return out


def _read_starts(r: KeyReader, robot: str, nx: int) -> tuple[str, dict[str, Any]]:
    s = r.sub("starts")
    choices = [g for g, rb in START_GENERATORS.items() if rb in (None, robot)]
    gen = s.choice("generator", choices)
    widths = (3, nx) if robot == "diffdrive" else (nx,)
    if gen == "explicit":
        opts: dict[str, Any] = {"states": s.matrix("states", widths)}
    elif gen == "uniform":
        width = len(s.raw("low", expected="a list of numbers") or ())
        if width not in widths:
            raise s.error("low", f"a list of {' or '.join(map(str, widths))} numbers",
                          s.mapping["low"])
        opts = {"low": s.vector("low", width), "high": s.vector("high", width)}
        if any(lo > hi for lo, hi in zip(opts["low"], opts["high"], strict=True)):
            raise s.error("high", "values >= low", list(opts["high"]))
    elif gen == "boundary":
        opts = {"x": s.number("x", BOUNDARY_X, positive=True),
                "y_range": s.vector("y_range", 2, BOUNDARY_Y_RANGE)}
    elif gen == "stadium":
        opts = {"position_jitter_m": s.number("position_jitter_m", STADIUM_POSITION_JITTER),
                "heading_jitter_rad": s.number("heading_jitter_rad", STADIUM_HEADING_JITTER)}
    else:
        opts = {"edge_m": s.number("edge_m", CUBE_EDGE, positive=True),
                "centre": s.vector("centre", 3, (0.0, 0.0, 0.0))}
    s.finish()
    return gen, opts


def _read_seeds(r: KeyReader) -> tuple[int, ...]:
    value = r.raw("seeds", expected="a list of integers or {first: int, count: int}")
    if isinstance(value, dict):
        s = r.sub("seeds")
        first, count = s.integer("first", 0), s.integer("count", minimum=1)
        s.finish()
        return tuple(range(first, first + count))
    if not isinstance(value, list) or not value or not all(
            isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value):
        raise r.error("seeds", "a non-empty list of integers >= 0 or {first, count}", value)
    if len(set(value)) != len(value):
        raise r.error("seeds", "distinct seeds", value)
    return tuple(value)


def _read_environment(r: KeyReader, robot: str, source: str) -> dict[str, Any]:
    """The robot's environment keys: the diff-drive's friction field(s), the quadrotor's wind
    (and adaptation wind), the mass-spring-damper's mass."""
    values: dict[str, Any] = {}
    if robot == "diffdrive":
        fr = r.raw("field", expected="a friction field mapping")
        if isinstance(fr, dict) and "per_seed" in fr:
            f = r.sub("field")
            items = f.raw("per_seed")
            if not isinstance(items, list) or not items:
                raise f.error("per_seed", "a non-empty list of friction fields", items)
            values["fields"] = tuple(_read_field(KeyReader(source, item, f"field.per_seed[{i}]."))
                                     for i, item in enumerate(items))
            f.finish()
        else:
            values["fields"] = (_read_field(r.sub("field")),)
    elif robot == "quadrotor":
        values["wind"] = _read_wind(r.sub("wind", {"name": "constant"}))
        if r.has("adaptation_wind"):
            values["adaptation_wind"] = _read_wind(r.sub("adaptation_wind"))
    else:
        m = r.sub("mass", {"value": 5.0})
        if m.has("regime"):
            values["mass"] = {"regime": m.choice("regime", ("standard", "moderate", "extreme")),
                              "changing": m.boolean("changing", False)}
        else:
            values["mass"] = {"mass": m.number("value", positive=True),
                              "changing": m.boolean("changing", False)}
        m.finish()
    return values


def _read_success(r: KeyReader, task: str) -> dict[str, Any]:
    """The task's success keys (tolerances, the path's fail bound, the quadrotor's window)."""
    values: dict[str, Any] = {}
    success = r.sub("success", {})
    if task in ("goal", "msd_goal"):
        values["tolerance_m"] = success.number("tolerance_m", GOAL_TOLERANCE_M, positive=True)
    if task == "msd_goal":
        values["velocity_tolerance_m_s"] = success.number(
            "velocity_tolerance_m_s", MSD_VELOCITY_TOLERANCE_M_S, positive=True)
    if task == "path":
        values["fail_rmse_m"] = success.number("fail_rmse_m", FAIL_RMSE_M, positive=True)
    if task in ("hover", "circle"):
        values["window_s"] = success.number("window_s", QUAD_WINDOW_S, positive=True)
    success.finish()
    return values


def parse_scenario(doc: Any, source: str = "scenario", base_dir: Path = Path(".")) -> Scenario:
    """A :class:`Scenario` from a parsed YAML document; ``base_dir`` resolves the planner
    file. Raises :class:`ScenarioError` naming ``source`` and the key on any problem."""
    r = KeyReader(source, doc)
    robot = r.choice("robot", ROBOT_NAMES)
    spec = get_robot(robot)
    tasks = [t for t, rb in TASK_ROBOTS.items() if rb == robot]
    task = r.choice("task", tasks)
    planner_name = r.string("planner")
    planner_file = resolve_planner_file(planner_name, base_dir)
    try:
        settings = from_ros_params_file(MPPISettings, planner_file, NODE_NAME)
    except SettingsError as exc:
        raise ScenarioError(f"{source}: key 'planner': expected an MPPI params file "
                            f"({planner_name!r} -> {planner_file}): {exc}") from exc
    if settings.robot != robot:
        raise r.error("planner", f"an MPPI params file for robot {robot!r}",
                      f"{planner_name} (robot {settings.robot!r})")
    values: dict[str, Any] = {}
    if task in ("goal", "hover", "msd_goal"):
        goal_len = {"goal": 2, "hover": 3, "msd_goal": 1}[task]
        default = (0.0,) * goal_len
        values["goal"] = r.vector("goal", goal_len, default)
    if task in ("path", "circle"):
        values["reference"] = _read_reference(r, task)
    starts, start_options = _read_starts(r, robot, spec.nx)
    if starts == "stadium" and task != "path":
        raise r.error("starts.generator", "'stadium' only with task: path", starts)
    values.update(_read_environment(r, robot, source))
    values.update(_read_success(r, task))
    if task == "path":
        ref = values["reference"]
        path = stadium_path() if ref["type"] == "stadium" else \
            waypoint_path(ref["points"], ref["closed"])
        limit_default = Scenario.default_path_limit(path, settings)
    else:
        limit_default = DEFAULT_STEP_LIMITS[task]
    step_limit = r.integer("step_limit", limit_default, minimum=1)
    if step_limit <= spec.history_len:
        raise r.error("step_limit", f"more than the {spec.history_len} warm-up steps (the "
                      f"{robot}'s history length)", step_limit)
    scenario = Scenario(
        name=r.string("name", Path(source).stem), robot=robot, task=task,
        planner_file=planner_file, settings=settings, starts=starts,
        start_options=start_options, seeds=_read_seeds(r), step_limit=step_limit,
        source=source, description=r.string("description", ""),
        **values)
    r.finish()
    check_value(r, "starts", "start states valid for the robot", lambda: scenario.start_state(0))
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file (:func:`parse_scenario`)."""
    path = Path(path)
    return parse_scenario(read_yaml(path, "scenario file", ScenarioError), str(path),
                          path.parent)


def scenario_dir() -> Path:
    """The package's ``config/scenarios`` folder (source tree or colcon share/)."""
    try:
        return package_config_dir() / "scenarios"
    except Exception:  # noqa: BLE001 - ament index absent or package not installed
        return PACKAGE_CONFIG / "scenarios"
