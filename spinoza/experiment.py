"""One headless episode as a library function: a :class:`RunSpec` in, the run's metrics out.

``spinoza run`` and every run of ``spinoza sweep`` (:mod:`spinoza.sweep`) go through :class:`Episode`:
the scenario loaded, a :class:`~spinoza.simulation.Simulation` with its agent set up for the spec's
sensor and parameters, the task started (explore, or go to a goal), then the loop stepped while the
agent goes to its goal or explores, up to ``max_sim_time`` simulated seconds, with a
:class:`~spinoza.metrics.Monitor` beside it. :func:`run_episode` is the whole of it as one pure
function of its spec (the same spec, the same result, bit for bit, except the timing keys
:data:`TIMING_KEYS`).

The result is :meth:`Monitor.summary <spinoza.metrics.Monitor.summary>` plus what the comparison of
runs needs:

* ``explored_over_time``: ``{"t": [...], "explored": [...]}``, the explored fraction (the share of the
  truly free cells reachable from the start that the map classes as known, as ``explored_fraction``)
  at the start, at the first frame at or after every :data:`SERIES_EVERY` simulated seconds, and at
  the end; a world whose walls or obstacles change is scored against its truth of the moment;
* ``completion_time`` (s simulated) and ``completion_distance`` (m travelled) when the task ended
  done (exploration complete, goal reached), None when it did not within ``max_sim_time``;
* ``explored_90_time``: the time (s) of the first frame whose explored fraction reached
  :data:`EXPLORED_MARK` (None if none did): a speed to compare even when runs do not finish;
* ``spec`` (:meth:`RunSpec.as_dict`), ``run_key`` (:attr:`RunSpec.key`) and ``code_version``
  (:func:`code_version`).

Parameters (``--set`` of the sweep) are dotted names into :class:`~spinoza.agent.AgentConfig`:
``near_offset``, ``grid.update``, ``stereo.uniqueness_ratio``, ``tracker`` (``none`` turns an
optional stage off, ``default`` turns it on with its defaults; a name inside an optional stage that
is off, ``looking.reach``, turns it on with that value). :func:`parse_param` reads a value by
the field's declared type (bool ``true``/``false``, int, float, a ``Literal``'s words, ``none`` for
an optional field) and :func:`apply_params` builds the config, whose own checks then run: a name that
is not a field, a value of the wrong kind or one the config refuses raises :class:`ParamError`
naming the parameter. Some values only the run can refuse (``near_hold``, ``blind_run`` and
``floor_texture_rate`` are checked when the agent starts): those fail their run, not the sweep.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

import numpy as np

import spinoza
from spinoza import metrics
from spinoza.agent import AgentConfig, Mode, Status
from spinoza.mapping.localisation import LocalisationConfig
from spinoza.sim.scenario import SCENARIO_DIR, Scenario, load_scenario
from spinoza.simulation import SENSORS, Simulation, SimulationConfig, sensor_setup

Task = Literal["explore", "goal"]
TASKS: tuple[str, ...] = get_args(Task)
DEFAULT_MAX_SIM_TIME = 1200.0  # s, as `spinoza run`
SERIES_EVERY = 5.0  # s simulated between samples of explored_over_time
MAX_SNAPSHOTS = 64  # grids an Episode keeps for the figures of exploration in progress, at most
EXPLORED_MARK = 0.9  # explored_90_time: the first frame with this explored fraction
# keys of a result that depend on the machine's speed, not on the spec (all else is deterministic)
TIMING_KEYS = ("wall_time", "real_time_factor")
ParamValue = bool | int | float | str | None


class ParamError(ValueError):
    """A parameter name or value the agent's configuration refuses; the message names it."""


class GoalError(ValueError):
    """A goal the agent refuses (outside the world)."""


# -- the spec -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunSpec:
    """One run: ``scenario`` (a shipped name or a file, as ``spinoza run --scenario``), ``seed``
    (None: the scenario's), ``sensor`` (a :data:`~spinoza.simulation.SENSORS` name), ``task``
    (``explore`` or ``goal``, with ``goal`` (x, y) m), ``params`` (dotted name, value) pairs
    over the :class:`~spinoza.agent.AgentConfig` defaults (module docstring), ``max_sim_time`` (s
    simulated), ``localise`` (the localiser on), ``rig`` (a rig file, implying raw cameras) and
    ``resolution`` (m per cell of a map-file scenario). ValueError naming the field when invalid."""

    scenario: str
    seed: int | None = None
    sensor: str = "stereo"
    task: Task = "explore"
    goal: tuple[float, float] | None = None
    params: tuple[tuple[str, ParamValue], ...] = ()
    max_sim_time: float = DEFAULT_MAX_SIM_TIME
    localise: bool = False
    rig: str | None = None
    resolution: float | None = None

    def __post_init__(self) -> None:
        if not self.scenario:
            raise ValueError("scenario: must name a scenario")
        if self.seed is not None and not (
            isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0
        ):
            raise ValueError(f"seed: must be a non-negative integer, not {self.seed!r}")
        if self.sensor not in SENSORS:
            raise ValueError(f"sensor: must be one of {', '.join(SENSORS)}, not {self.sensor!r}")
        if self.task not in TASKS:
            raise ValueError(f"task: must be one of {', '.join(TASKS)}, not {self.task!r}")
        if (self.task == "goal") != (self.goal is not None):
            raise ValueError("goal: a goal task needs a goal (x, y), and only a goal task takes one")
        if self.goal is not None and not (
            len(self.goal) == 2 and all(isinstance(v, int | float) and math.isfinite(v) for v in self.goal)
        ):
            raise ValueError(f"goal: must be two finite numbers (m), not {self.goal!r}")
        limit = self.max_sim_time
        if not (isinstance(limit, int | float) and math.isfinite(limit) and limit > 0):
            raise ValueError(f"max_sim_time: must be a positive number of seconds, not {limit!r}")
        names = [name for name, _ in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"params: a parameter is set twice: {names}")

    def as_dict(self) -> dict[str, Any]:
        """The spec as JSON-ready values (``params`` a name -> value mapping)."""
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "sensor": self.sensor,
            "task": self.task,
            "goal": None if self.goal is None else [float(v) for v in self.goal],
            "params": dict(sorted(self.params)),
            "max_sim_time": float(self.max_sim_time),
            "localise": self.localise,
            "rig": self.rig,
            "resolution": self.resolution,
        }

    @property
    def key(self) -> str:
        """A stable key of the spec: 16 hex digits of the SHA-256 of its canonical JSON (sorted keys,
        the parameters sorted by name), the same in every process and on every machine."""
        text = json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def configs(self) -> tuple[SimulationConfig, AgentConfig]:
        """The simulation's and the agent's configs of this run; ParamError for a bad parameter."""
        carried, views = sensor_setup(self.sensor)
        base = AgentConfig(views=views, localisation=LocalisationConfig() if self.localise else None)
        return SimulationConfig(carried=carried, rig_file=self.rig), apply_params(base, self.params)


@lru_cache(maxsize=1)
def code_version() -> str:
    """16 hex digits of the SHA-256 over the contents of the package's Python sources and the shipped
    scenarios and rig files, with their paths: the same on a fresh clone as here (no git needed), and
    different as soon as one of them changes. Cached per process."""
    package = Path(spinoza.__file__).resolve().parent
    files = [
        (p.relative_to(package.parent), p) for p in package.rglob("*.py") if "__pycache__" not in p.parts
    ]
    if SCENARIO_DIR.is_dir():
        files += [(p.relative_to(SCENARIO_DIR.parent), p) for p in SCENARIO_DIR.rglob("*") if p.is_file()]
    digest = hashlib.sha256()
    for relative, path in sorted(files):
        digest.update(relative.as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def scenario_digest(scenario: Scenario) -> str:
    """16 hex digits of the SHA-256 of the validated scenario's canonical JSON: a scenario file's
    content, which a name or a path alone does not pin down."""
    text = json.dumps(scenario.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# -- parameters -----------------------------------------------------------------------------------

_TRUE, _FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")
_NONE = ("none", "null", "off")


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _optional(hint: Any) -> tuple[Any, bool]:
    """(the type inside ``X | None``, True) or (``hint``, False)."""
    if get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(get_args(hint)) == 2:
            return args[0], True
    return hint, False


def _coerce(name: str, hint: Any, value: object) -> ParamValue:
    """``value`` (text from the command line, or a YAML/JSON scalar) as the field's declared type."""
    inner, optional = _optional(hint)
    text = value.strip() if isinstance(value, str) else None
    if optional and (value is None or (text is not None and text.lower() in _NONE)):
        return None
    if get_origin(inner) is Literal:
        words = get_args(inner)
        if value not in words:
            raise ParamError(f"{name}: must be one of {', '.join(map(str, words))}, not {value!r}")
        return typing.cast(ParamValue, value)
    if inner is bool:
        if isinstance(value, bool):
            return value
        if text is not None and text.lower() in _TRUE + _FALSE:
            return text.lower() in _TRUE
        raise ParamError(f"{name}: must be true or false, not {value!r}")
    if inner is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        try:
            return int(text) if text is not None else _fail(name, "a whole number", value)
        except ValueError:
            return _fail(name, "a whole number", value)
    if inner is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        try:
            return float(text) if text is not None else _fail(name, "a number", value)
        except ValueError:
            return _fail(name, "a number", value)
    if inner is str:
        return str(value)
    raise ParamError(f"{name}: a parameter of type {inner} cannot be set here")


def _fail(name: str, kind: str, value: object) -> typing.NoReturn:
    raise ParamError(f"{name}: must be {kind}, not {value!r}")


def _field_names(cls: type) -> str:
    return ", ".join(f.name for f in dataclasses.fields(cls))


def _set(config: Any, path: list[str], value: object, name: str) -> tuple[Any, ParamValue]:
    """``config`` (a dataclass) with ``path`` set to ``value``: the new config and the parsed value."""
    cls = type(config)
    head = path[0]
    if head not in {f.name for f in dataclasses.fields(cls)}:
        raise ParamError(f"{name}: {cls.__name__} has no parameter {head!r} (it has {_field_names(cls)})")
    hint = _hints(cls)[head]
    inner, optional = _optional(hint)
    current = getattr(config, head)
    new: Any
    parsed: ParamValue
    if dataclasses.is_dataclass(inner):
        if len(path) == 1:  # the stage itself: none (off) or default (on, its defaults)
            text = str(value).strip().lower()
            if optional and (value is None or text in _NONE):
                new, parsed = None, None
            elif text in ("default", "on"):
                new, parsed = typing.cast(Any, inner)(), "default"
            else:
                allowed = "none or default" if optional else "default"
                raise ParamError(
                    f"{name}: {head} is a group of parameters: set one ({head}.NAME=V) or {allowed}"
                )
        else:
            base = typing.cast(Any, inner)() if current is None else current
            new, parsed = _set(base, path[1:], value, name)
    else:
        if len(path) > 1:
            raise ParamError(f"{name}: {cls.__name__}.{head} has no parameters inside it")
        parsed = _coerce(name, hint, value)
        new = parsed
    try:
        return dataclasses.replace(config, **{head: new}), parsed
    except (ValueError, TypeError) as error:
        raise ParamError(f"{name}: {error}") from None


def parse_param(name: str, value: object, base: AgentConfig | None = None) -> ParamValue:
    """The value of the dotted parameter ``name`` (text or a scalar) as its field's type, checked by
    the config it lands in; ParamError naming it when the name or the value is refused."""
    _, parsed = _set(AgentConfig() if base is None else base, name.split("."), value, name)
    return parsed


def apply_params(config: AgentConfig, params: Iterable[tuple[str, object]]) -> AgentConfig:
    """``config`` with each (dotted name, value) set in turn (:func:`parse_param`'s rules)."""
    for name, value in params:
        config, _ = _set(config, name.split("."), value, name)
    return config


# -- the episode ----------------------------------------------------------------------------------


@dataclass
class Snapshot:
    """The map at one instant of a run: ``time`` (s simulated), the grid's ``values`` (uint8[R, C],
    row 0 at the map's minimum y), ``explored`` (the explored fraction then) and ``origin`` (m, the
    grid's cell (0, 0) corner then: the map grows)."""

    time: float
    values: np.ndarray = field(repr=False)
    explored: float
    origin: tuple[float, float] = (0.0, 0.0)


class Episode:
    """One run of a spec, stepped by :meth:`step` or :meth:`run` (module docstring).

    ``scenario`` the loaded scenario when the caller has it (else loaded from the spec);
    ``keep_snapshots``: keep the grid at samples of ``explored_over_time`` (:attr:`snapshots`), for
    the figures of exploration in progress: every sample, or every 2nd, 4th, ... once more than
    :data:`MAX_SNAPSHOTS` would be kept, so that a long run in a large building holds a bounded
    number of grids, evenly spread over its time. Raises ScenarioError for a bad scenario, ParamError
    for a bad parameter and GoalError for a goal outside the world, before any step.
    """

    def __init__(self, spec: RunSpec, scenario: Scenario | None = None, keep_snapshots: bool = False) -> None:
        self.spec = spec
        self.scenario = (
            load_scenario(spec.scenario, resolution=spec.resolution) if scenario is None else scenario
        )
        sim_config, agent_config = spec.configs()
        self.sim = Simulation.with_agent(sim_config, agent_config)
        self.sim.reset(self.scenario, spec.seed)
        agent, world = self.sim.agent, self.sim.world
        assert agent is not None and world is not None
        self.agent, self.world = agent, world
        if spec.goal is not None:
            try:
                self.sim.set_goal(spec.goal[0], spec.goal[1])
            except ValueError as error:
                raise GoalError(str(error)) from None
        else:
            agent.start_exploring()
        self.monitor = metrics.Monitor()
        self.monitor.observe(self.sim)
        # (t, true x, y, theta, odometry x, y, theta, map x, y, theta) after every step
        self.trajectory: list[tuple[float, ...]] = []
        self.keep_snapshots = keep_snapshots
        self.snapshots: list[Snapshot] = []
        self._snapshot_stride = 1  # samples of the series per snapshot kept
        self.series_t: list[float] = []
        self.series_explored: list[float] = []
        self.explored_90_time: float | None = None
        self._truth_key: tuple[int, int] | None = None
        self._reachable = np.zeros((0, 0), dtype=bool)
        self._frames = -1
        self._explored = 0.0
        self._next_sample = 0.0
        self._sample()

    @property
    def running(self) -> bool:
        """Whether the task goes on: the agent goes to its goal or explores, within the time limit."""
        return (
            self.agent.mode in (Mode.GOTO, Mode.EXPLORE) and self.world.time < self.spec.max_sim_time - 1e-9
        )

    @property
    def done(self) -> bool:
        """Whether the task ended done: the goal reached, or exploration complete."""
        return self.agent.status in (Status.REACHED, Status.EXPLORED)

    def step(self) -> None:
        """One control period of the loop, with the metrics and the samples it feeds."""
        self.sim.step()
        self.monitor.observe(self.sim)
        world, agent = self.world, self.agent
        p, o, m = world.robot_pose().wrapped(), agent.T_odom_robot.wrapped(), agent.T_map_robot.wrapped()
        self.trajectory.append((world.time, p.x, p.y, p.theta, o.x, o.y, o.theta, m.x, m.y, m.theta))
        self._sample()

    def run(self, progress: Callable[[Episode], None] | None = None) -> dict[str, Any]:
        """Step while :attr:`running`, calling ``progress(self)`` after each step; the result."""
        while self.running:
            self.step()
            if progress is not None:
                progress(self)
        return self.result()

    def explored_fraction(self) -> float:
        """The explored fraction of the map now (the module docstring), against the truth now."""
        world, agent = self.world, self.agent
        key = (world.world_token, world.static_version)
        if key != self._truth_key:
            resolution = agent.grid.resolution
            start = metrics.raster_cell(self.scenario.robot.start, resolution)
            truth = world.raster(resolution)
            self._reachable = metrics.reachable_free(truth, start, self.scenario.robot.radius, resolution)
            self._truth_key = key
        total = int(self._reachable.sum())
        known = self.sim.agent_classes() >= 0
        return float((known & self._reachable).sum() / total) if total else 0.0

    def _sample(self) -> None:
        """On a new frame, the explored fraction (and its mark); on a sample time, the series."""
        agent, now = self.agent, self.world.time
        if agent.frames != self._frames:
            self._frames = agent.frames
            self._explored = self.explored_fraction()
            if self.explored_90_time is None and self._explored >= EXPLORED_MARK:
                self.explored_90_time = round(now, 3)
        if now >= self._next_sample - 1e-9:
            self._record(now)
            self._next_sample = (math.floor(now / SERIES_EVERY + 1e-9) + 1) * SERIES_EVERY

    def _record(self, now: float) -> None:
        if self.series_t and self.series_t[-1] == round(now, 3):
            return
        self.series_t.append(round(now, 3))
        self.series_explored.append(round(self._explored, 4))
        if self.keep_snapshots and (len(self.series_t) - 1) % self._snapshot_stride == 0:
            # the grid's values are read-only and replaced on every update: kept without a copy
            grid = self.agent.grid
            self.snapshots.append(Snapshot(now, grid.values, self._explored, grid.origin))
            if len(self.snapshots) > MAX_SNAPSHOTS:  # every other one goes: still evenly spread
                self.snapshots = self.snapshots[::2]
                self._snapshot_stride *= 2

    def result(self) -> dict[str, Any]:
        """The run's summary (:meth:`Monitor.summary <spinoza.metrics.Monitor.summary>`) and the
        module docstring's additions."""
        self._record(self.world.time)
        summary = self.monitor.summary(self.sim)
        done = self.done
        summary.update(
            completion_time=round(self.world.time, 3) if done else None,
            completion_distance=round(self.sim.distance_travelled, 3) if done else None,
            explored_90_time=self.explored_90_time,
            explored_over_time={"t": list(self.series_t), "explored": list(self.series_explored)},
            spec=self.spec.as_dict(),
            run_key=self.spec.key,
            code_version=code_version(),
        )
        return summary


def run_episode(
    spec: RunSpec, progress: Callable[[Episode], None] | None = None, scenario: Scenario | None = None
) -> dict[str, Any]:
    """Run ``spec`` headless to its end (:class:`Episode`); its result (module docstring)."""
    return Episode(spec, scenario).run(progress)


def strip_timing(result: Mapping[str, Any]) -> dict[str, Any]:
    """``result`` without its :data:`TIMING_KEYS`: what two runs of one spec share, bit for bit."""
    return {k: v for k, v in result.items() if k not in TIMING_KEYS}
