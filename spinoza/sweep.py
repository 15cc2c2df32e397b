"""Experiment sweeps: many headless runs as Ray tasks, one Parquet row per run, resumable.

A sweep is the product of scenarios x seeds x sensors x parameter values (:class:`SweepSpec`), in
that order, from a small YAML or JSON file and from the flags of ``spinoza sweep`` (a flag overrides
the file's key; ``--set`` overrides the file's ``set`` name by name)::

    scenarios: [lab, stripes]          # shipped names or scenario files
    seeds: 1-5                         # 5 means 1..5; also [1, 3] or "1-3,7"
    sensors: [stereo, binocular, ideal]
    set:                               # dotted AgentConfig names (spinoza.experiment)
      grid.update: [paper, guarded]
      near_offset: 0.25
    max_sim_time: 600                  # s simulated per run
    task: explore                      # or goal, with goal: [x, y]

Every run is one :class:`~spinoza.experiment.RunSpec` and :func:`spinoza.experiment.run_episode`, a
pure function of its spec. Everything the sweep is given is checked before anything runs (scenarios
loaded, sensors and parameters parsed, a goal inside every world, the table readable): bad input is
a :class:`SweepError` naming the flag or the key, and nothing is written.

**The table.** ``DIR/results.parquet`` (:data:`RESULTS`), one row per run, flat columns
(:func:`flatten`): the spec (``run_key``, ``scenario``, ``seed``, ``sensor``, ``task``, ``goal_x``,
``goal_y``, ``max_sim_time``, ``params`` as canonical JSON and one ``param.NAME`` column per
parameter), ``world`` (the scenario's name), every scalar metric of the run's summary (nested ones
by dotted names: ``trajectory.odometry.ate_rms_m``), the explored fraction over time as two list
columns (``explored_over_time_t`` s, ``explored_over_time``), the summary's lists (``events``,
``map_changes``) as JSON text, ``code_version`` (:func:`~spinoza.experiment.code_version`),
``scenario_digest``, ``error`` (None, or a bounded excerpt of the exception: its type, message and
innermost frames) and the timing columns :data:`TIMING_COLUMNS`. pandas, polars and pyarrow read it
as it is. The table is rewritten after every finished run (to a temporary file, then renamed over
the old one), so an interrupted sweep keeps its finished rows; its rows come in a fixed order (the
rows of other sweeps first, as they were, then this sweep's in its product order), whatever order
the runs finished in. ``DIR/sweep.json`` holds the last sweep's resolved spec.

**Resuming.** A run whose key (:attr:`RunSpec.key`), code version and scenario digest already have
a row is skipped; a row of another code version or scenario content is run again and replaced.
A failed row counts as done (it would fail again) unless ``retry_failed`` (``--retry-failed``), as
Ray Tune's ``resume_errored`` is off by default.

**Failures.** An exception in a run becomes its row (``error`` set, the metrics null) and the sweep
goes on; so does a Ray worker that dies (after Ray's own retries of the task).

**Ray.** Each run is a Ray task of one CPU. Locally ``ray.init(num_cpus=workers)`` (default: the
machine's cores) with no dashboard, no usage report, its logs and sockets in a temporary directory
removed at the end, Ray's token authentication on with a token of its own (in the environment, not
in ``~/.ray``), and no ``runtime_env`` (nothing is fetched: the workers import the installed
package); with ``address`` the same tasks go to a running cluster (whose nodes must hold the same
code: a worker whose :func:`~spinoza.experiment.code_version` differs from the driver's records an
error instead of a row of other code). When Ray is already initialised in the process, the sweep
uses it as it is and leaves it running. At most ``workers`` tasks are in flight. Each task runs numba
with one thread (the renderer's only parallel kernel): the workers share the cores. Before local
workers start, kernels whose numba cache is missing or stale are compiled once in the driver
(:mod:`server.warmup`), so that the workers load them from the cache beside the sources instead of
each compiling them. ``serial`` runs the same function in this process, one run after another,
without Ray.

**Determinism.** One spec gives identical rows, whatever the number of workers or serial, except
the timing columns :data:`TIMING_COLUMNS`: ``wall_time`` (s the loop's steps took, as in ``spinoza
run``), ``real_time_factor`` (simulated / wall), ``episode_wall_time`` (s of the whole task: load,
reset, loop, summary), ``finished_at`` (UTC, ISO 8601) and ``worker`` (host and process id).
"""

from __future__ import annotations

import datetime as dt
import itertools
import json
import math
import os
import secrets
import shutil
import socket
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import yaml

from spinoza.experiment import (
    DEFAULT_MAX_SIM_TIME,
    TASKS,
    ParamError,
    ParamValue,
    RunSpec,
    Task,
    code_version,
    parse_param,
    run_episode,
    scenario_digest,
)
from spinoza.sim.scenario import Scenario, ScenarioError, load_scenario
from spinoza.simulation import SENSORS

RESULTS = "results.parquet"
SPEC_FILE = "sweep.json"
TIMING_COLUMNS = ("wall_time", "real_time_factor", "episode_wall_time", "finished_at", "worker")
ERROR_LIMIT = 2000  # characters of an exception kept in a row
ERROR_FRAMES = 3  # innermost traceback frames kept
MAX_RUNS = 100_000  # runs in one sweep
MAX_SEED = 2**63 - 1
SPEC_KEYS = ("scenarios", "seeds", "sensors", "set", "max_sim_time", "task", "goal")
INSTALL_HINT = "Ray is not installed: pip install -e '.[sweep]' (or run without Ray: --serial)"
ARROW_HINT = "pyarrow is not installed: pip install -e '.[sweep]'"


class SweepError(ValueError):
    """Bad sweep input; the message names the flag or the spec file's key."""


# -- the spec -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSpec:
    """The product to run: ``scenarios`` x ``seeds`` x ``sensors`` x every combination of the
    ``params`` values ((dotted name, values) pairs, in the order given), each run ``task`` (with
    ``goal``) for at most ``max_sim_time`` simulated seconds."""

    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    sensors: tuple[str, ...] = ("stereo",)
    params: tuple[tuple[str, tuple[ParamValue, ...]], ...] = ()
    max_sim_time: float = DEFAULT_MAX_SIM_TIME
    task: Task = "explore"
    goal: tuple[float, float] | None = None

    def runs(self) -> list[RunSpec]:
        """The runs, scenarios outermost, then seeds, sensors and parameter values."""
        names = [name for name, _ in self.params]
        combos = list(itertools.product(*(values for _, values in self.params)))
        return [
            RunSpec(
                scenario=scenario,
                seed=seed,
                sensor=sensor,
                task=self.task,
                goal=self.goal,
                params=tuple(sorted(zip(names, combo, strict=True))),
                max_sim_time=self.max_sim_time,
            )
            for scenario in self.scenarios
            for seed in self.seeds
            for sensor in self.sensors
            for combo in combos
        ]

    def as_dict(self) -> dict[str, Any]:
        return {
            "scenarios": list(self.scenarios),
            "seeds": list(self.seeds),
            "sensors": list(self.sensors),
            "set": {name: list(values) for name, values in self.params},
            "max_sim_time": self.max_sim_time,
            "task": self.task,
            "goal": None if self.goal is None else list(self.goal),
        }


def parse_seeds(value: object, what: str) -> tuple[int, ...]:
    """Seeds from ``N`` (1..N), a range ``A-B``, a list ``A,B`` or a mix (``1-3,7``), or a YAML list
    of integers; SweepError naming ``what`` when not whole numbers >= 0, or none, or repeated."""
    if isinstance(value, bool):
        raise SweepError(f"{what}: expected seeds (N, A-B or A,B,...), got {value!r}")
    if isinstance(value, int):
        if value < 1:
            raise SweepError(f"{what}: a count of seeds must be at least 1, got {value}")
        seeds: list[int] = list(range(1, value + 1)) if value <= MAX_RUNS else []
        if not seeds:
            raise SweepError(f"{what}: at most {MAX_RUNS} seeds, got {value}")
        return tuple(seeds)
    if isinstance(value, list | tuple):
        parts: list[str] = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, int | str):
                raise SweepError(f"{what}: expected whole numbers, got {item!r}")
            parts.append(str(item))
        text = ",".join(parts)
        if not parts:
            raise SweepError(f"{what}: no seeds given")
        return _seed_list(text, what, single_is_count=False)
    if isinstance(value, str):
        return _seed_list(value, what, single_is_count=True)
    raise SweepError(f"{what}: expected seeds (N, A-B or A,B,...), got {value!r}")


def _seed_list(text: str, what: str, single_is_count: bool) -> tuple[int, ...]:
    items = [part.strip() for part in text.split(",")]
    if not all(items):
        raise SweepError(f"{what}: expected seeds (N, A-B or A,B,...), got {text!r}")
    if single_is_count and len(items) == 1 and "-" not in items[0]:
        try:
            count = int(items[0])
        except ValueError:
            raise SweepError(f"{what}: expected seeds (N, A-B or A,B,...), got {text!r}") from None
        return parse_seeds(count, what)
    seeds: list[int] = []
    for item in items:
        low, sep, high = item.partition("-")
        try:
            a = int(low)
            b = int(high) if sep else a
        except ValueError:
            raise SweepError(f"{what}: expected whole numbers >= 0 in {text!r}, got {item!r}") from None
        if a < 0 or b < a or b > MAX_SEED:
            raise SweepError(f"{what}: {item!r} is not a range of seeds A-B with 0 <= A <= B")
        if b - a + len(seeds) >= MAX_RUNS:
            raise SweepError(f"{what}: at most {MAX_RUNS} seeds")
        seeds.extend(range(a, b + 1))
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"{what}: a seed is given twice in {text!r}")
    return tuple(seeds)


def _names(value: object, what: str) -> tuple[str, ...]:
    """A comma-separated text or a YAML list of names, none empty or repeated."""
    items: list[object]
    if isinstance(value, str):
        items = [part.strip() for part in value.split(",")]
    elif isinstance(value, list | tuple):
        items = list(value)
    else:
        raise SweepError(f"{what}: expected names (A,B,...), got {value!r}")
    if not items or not all(isinstance(item, str) and item.strip() for item in items):
        raise SweepError(f"{what}: expected non-empty names (A,B,...), got {value!r}")
    names = tuple(cast(str, item).strip() for item in items)
    if len(set(names)) != len(names):
        raise SweepError(f"{what}: a name is given twice in {value!r}")
    return names


def parse_set(text: str) -> tuple[str, list[str]]:
    """``--set PARAM=V1,V2``: the parameter's name and its values as text."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not name or not values.strip():
        raise SweepError(f"--set: expected PARAM=V1,V2,..., got {text!r}")
    parts = [part.strip() for part in values.split(",")]
    if not all(parts):
        raise SweepError(f"--set {name}: an empty value in {values!r}")
    return name, parts


def read_spec_file(path: Path) -> dict[str, Any]:
    """A sweep spec file (YAML or JSON: JSON is YAML), its keys checked against :data:`SPEC_KEYS`."""
    try:
        if not path.is_file():
            raise SweepError(f"SPEC: {path} is not a file")
        if path.stat().st_size > 1 << 20:
            raise SweepError(f"SPEC: {path} is larger than 1 MiB")
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise SweepError(f"SPEC: cannot read {path}: {error.strerror}") from None
    except UnicodeDecodeError:
        raise SweepError(f"SPEC: {path} is not UTF-8 text") from None
    except yaml.YAMLError as error:
        raise SweepError(f"SPEC: {path} is not YAML or JSON: {str(error).splitlines()[0]}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SweepError(f"SPEC: {path} must hold a mapping of {', '.join(SPEC_KEYS)}")
    unknown = [str(key) for key in data if key not in SPEC_KEYS]
    if unknown:
        raise SweepError(f"SPEC: {path}: unknown key {unknown[0]!r} (known: {', '.join(SPEC_KEYS)})")
    return data


@dataclass
class SweepInput:
    """What a sweep is given, as text or the spec file's values, before it is checked: ``file`` the
    spec file's mapping (:func:`read_spec_file`), the rest the flags (None: not given)."""

    file: Mapping[str, Any] = field(default_factory=dict)
    file_name: str = "SPEC"
    scenarios: str | None = None
    seeds: str | None = None
    sensors: str | None = None
    sets: Sequence[str] = ()
    max_sim_time: float | None = None
    task: str | None = None
    goal: str | None = None


def resolve(given: SweepInput) -> SweepSpec:
    """The sweep's spec from the file and the flags (a flag wins); SweepError naming what is wrong."""
    file = given.file

    def source(flag: str, key: str, value: object) -> tuple[object, str]:
        return (value, flag) if value is not None else (file.get(key), f"{given.file_name}: {key}")

    value, what = source("--scenarios", "scenarios", given.scenarios)
    if value is None:
        raise SweepError("--scenarios: give the scenarios to run (A,B,...), here or in SPEC")
    scenarios = _names(value, what)
    value, what = source("--seeds", "seeds", given.seeds)
    seeds = parse_seeds(1 if value is None else value, what)
    value, what = source("--sensors", "sensors", given.sensors)
    sensors = ("stereo",) if value is None else _names(value, what)
    for sensor in sensors:
        if sensor not in SENSORS:
            raise SweepError(f"{what}: unknown sensor {sensor!r} (known: {', '.join(SENSORS)})")
    value, what = source("--max-sim-time", "max_sim_time", given.max_sim_time)
    if value is None:
        max_sim_time = DEFAULT_MAX_SIM_TIME
    elif (
        isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    ):
        max_sim_time = float(value)
    else:
        raise SweepError(f"{what}: must be a positive number of seconds, got {value!r}")
    value, what = source("--task", "task", given.task)
    task = "explore" if value is None else value
    if task not in TASKS:
        raise SweepError(f"{what}: must be one of {', '.join(TASKS)}, got {task!r}")
    goal = _goal(*source("--goal", "goal", given.goal))
    if task == "goal" and goal is None:
        raise SweepError("--goal: a goal task needs a goal X,Y")
    if task == "explore" and goal is not None:
        task = "goal"  # a goal given makes every run a goal task
    params = _params(file.get("set"), given.file_name, given.sets)
    count = len(scenarios) * len(seeds) * len(sensors) * math.prod(len(v) for _, v in params)
    if count > MAX_RUNS:
        raise SweepError(f"--seeds/--set: {count} runs, more than the limit of {MAX_RUNS}")
    return SweepSpec(scenarios, seeds, sensors, params, max_sim_time, cast(Task, task), goal)


def _goal(value: object, what: str) -> tuple[float, float] | None:
    if value is None:
        return None
    parts = value.split(",") if isinstance(value, str) else value
    try:
        x, y = (float(v) for v in cast(Iterable[Any], parts))
    except (TypeError, ValueError):
        raise SweepError(f"{what}: expected X,Y in metres, got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise SweepError(f"{what}: expected finite X,Y in metres, got {value!r}")
    return (x, y)


def _params(
    from_file: object, file_name: str, flags: Sequence[str]
) -> tuple[tuple[str, tuple[ParamValue, ...]], ...]:
    """The parameters' values, each parsed by its field's type (the flags' replace the file's)."""
    raw: dict[str, tuple[list[object], str]] = {}
    if from_file is not None:
        if not isinstance(from_file, dict):
            raise SweepError(f"{file_name}: set: expected a mapping of PARAM: [V1, V2]")
        for name, values in from_file.items():
            items = list(values) if isinstance(values, list) else [values]
            if not items:
                raise SweepError(f"{file_name}: set: {name}: no values")
            raw[str(name)] = (items, f"{file_name}: set: {name}")
    for text in flags:
        name, parts = parse_set(text)
        if name in raw and raw[name][1].startswith("--set"):
            raise SweepError(f"--set {name}: given twice")
        raw[name] = (list(parts), f"--set {name}")
    out: list[tuple[str, tuple[ParamValue, ...]]] = []
    for name, (items, what) in raw.items():
        try:
            values = tuple(parse_param(name, item) for item in items)
        except ParamError as error:
            raise SweepError(f"{what}: {error}") from None
        if len(set(map(repr, values))) != len(values):
            raise SweepError(f"{what}: a value is given twice in {items!r}")
        out.append((name, values))
    return tuple(out)


# -- rows -----------------------------------------------------------------------------------------

# summary keys the spec columns already hold (``scenario`` becomes ``world``: the scenario's name)
_SPEC_OWNED = ("seed", "sensor", "goal", "spec", "run_key", "code_version", "explored_over_time")


def flatten(value: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A summary as flat columns: nested mappings by dotted names (an empty one as None), lists and
    tuples as JSON text."""
    out: dict[str, Any] = {}
    for key, item in value.items():
        name = f"{prefix}{key}"
        if isinstance(item, Mapping):
            if item:
                out.update(flatten(item, f"{name}."))
            else:
                out[name] = None
        elif isinstance(item, list | tuple):  # one type per column, whatever a row's list holds
            out[name] = json.dumps(item, sort_keys=True, default=str)
        else:
            out[name] = item
    return out


def spec_columns(spec: RunSpec) -> dict[str, Any]:
    """The spec as the row's first columns (the module docstring)."""
    columns: dict[str, Any] = {
        "run_key": spec.key,
        "scenario": spec.scenario,
        "seed": spec.seed,
        "sensor": spec.sensor,
        "task": spec.task,
        "goal_x": None if spec.goal is None else float(spec.goal[0]),
        "goal_y": None if spec.goal is None else float(spec.goal[1]),
        "max_sim_time": float(spec.max_sim_time),
        "params": json.dumps(dict(sorted(spec.params)), sort_keys=True),
    }
    for name, value in sorted(spec.params):
        columns[f"param.{name}"] = value
    return columns


def make_row(
    spec: RunSpec,
    result: Mapping[str, Any] | None,
    error: str | None,
    version: str,
    digest: str | None,
    episode_wall_time: float,
) -> dict[str, Any]:
    """One run's row: spec columns, ``world``, the flattened metrics (none on failure), the series,
    the provenance, ``error`` and the timing columns."""
    row = spec_columns(spec)
    if result is not None:
        summary = {k: v for k, v in result.items() if k not in _SPEC_OWNED}
        summary["world"] = summary.pop("scenario", None)
        flat = flatten(summary)
        row["world"] = flat.pop("world")
        timing = {k: flat.pop(k, None) for k in ("wall_time", "real_time_factor")}
        row.update(flat)
        series = result.get("explored_over_time") or {"t": [], "explored": []}
        row["explored_over_time_t"] = [float(v) for v in series["t"]]
        row["explored_over_time"] = [float(v) for v in series["explored"]]
    else:
        timing = {"wall_time": None, "real_time_factor": None}
    row.update(
        code_version=version,
        scenario_digest=digest,
        error=error,
        **timing,
        episode_wall_time=round(episode_wall_time, 3),
        finished_at=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        worker=f"{socket.gethostname()}:{os.getpid()}",
    )
    return row


def error_excerpt(error: BaseException) -> str:
    """The exception's type and message and its innermost frames, at most :data:`ERROR_LIMIT`
    characters."""
    head = "".join(traceback.format_exception_only(type(error), error)).strip()
    frames = traceback.extract_tb(error.__traceback__)[-ERROR_FRAMES:]
    where = "; ".join(f"{Path(f.filename).name}:{f.lineno} in {f.name}" for f in frames)
    text = f"{head} (at {where})" if where else head
    return text if len(text) <= ERROR_LIMIT else text[: ERROR_LIMIT - 3] + "..."


def execute(spec: RunSpec, expected_version: str | None = None, threads: int | None = None) -> dict[str, Any]:
    """Run ``spec`` and return its row; never raises for a failing run (its row holds the error).
    ``expected_version``: the driver's code version, checked against this process's; ``threads``:
    numba's thread count for this run (None: as it is)."""
    start = time.perf_counter()
    version, digest = code_version(), None
    try:
        if threads is not None:
            import numba

            numba.set_num_threads(max(1, min(threads, getattr(numba.config, "NUMBA_NUM_THREADS", 1))))
        if expected_version is not None and version != expected_version:
            raise RuntimeError(
                f"this worker runs code version {version}, the driver {expected_version}: "
                "install the same code on every node"
            )
        scenario = load_scenario(spec.scenario, resolution=spec.resolution)
        digest = scenario_digest(scenario)
        result = run_episode(spec, scenario=scenario)
    except Exception as error:  # a failing run is recorded in its row; the sweep goes on
        return make_row(spec, None, error_excerpt(error), version, digest, time.perf_counter() - start)
    return make_row(spec, result, None, version, digest, time.perf_counter() - start)


def _execute_task(spec: RunSpec, expected_version: str) -> dict[str, Any]:
    """The Ray task: one run with one numba thread (the workers share the cores)."""
    return execute(spec, expected_version, threads=1)


# -- the table ------------------------------------------------------------------------------------


def _arrow() -> Any:
    try:
        import pyarrow
        import pyarrow.parquet  # the submodule: pyarrow.parquet.write_table
    except ImportError:
        raise SweepError(ARROW_HINT) from None
    return pyarrow


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a results table (none when it does not exist); SweepError when unreadable."""
    if not path.exists():
        return []
    pa = _arrow()
    try:
        return cast(list[dict[str, Any]], pa.parquet.read_table(path).to_pylist())
    except (OSError, pa.ArrowException) as error:
        raise SweepError(f"--out: {path} is not a readable Parquet table: {error}") from None


def _column(pa: Any, values: list[Any]) -> Any:
    """The values as one Arrow column; values of kinds no one type holds (a number in one row, a
    word in another) as JSON text."""
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.array([None if v is None else json.dumps(v, default=str) for v in values])


def write_rows(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write ``rows`` as the Parquet table at ``path`` atomically (a temporary file beside it, then
    renamed over it): readers see the old table or the new one, never half of one. Columns in order
    of first appearance; a column's type is inferred over all its values (:func:`_column`)."""
    pa = _arrow()
    names: dict[str, None] = {}
    for row in rows:
        names.update(dict.fromkeys(row))
    table = pa.table({name: _column(pa, [row.get(name) for row in rows]) for name in names})
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pa.parquet.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


# -- running --------------------------------------------------------------------------------------


@dataclass
class SweepReport:
    """How a sweep went: ``runs`` in the spec, ``skipped`` (done before), ``ran`` now, of which
    ``failed``, ``replaced`` (rows of other code or scenario content run again), ``wall_time`` (s),
    the table's ``path`` and the rows of this sweep's runs in product order (``rows``)."""

    runs: int
    skipped: int
    ran: int
    failed: int
    replaced: int
    wall_time: float
    path: Path
    rows: list[dict[str, Any]] = field(repr=False, default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "runs": self.runs,
            "skipped": self.skipped,
            "ran": self.ran,
            "failed": self.failed,
            "replaced": self.replaced,
            "wall_time": round(self.wall_time, 3),
            "table": str(self.path),
        }


def check_scenarios(spec: SweepSpec) -> dict[str, Scenario]:
    """Every scenario of the sweep loaded (ScenarioError names the file and the field), and a goal
    inside each world; SweepError otherwise."""
    scenarios: dict[str, Scenario] = {}
    for name in spec.scenarios:
        try:
            scenarios[name] = load_scenario(name)
        except ScenarioError as error:
            raise SweepError(f"--scenarios: {str(error).splitlines()[0]}") from None
        if spec.goal is not None:
            width, height = scenarios[name].size
            x, y = spec.goal
            if not (0 <= x <= width and 0 <= y <= height):
                raise SweepError(f"--goal: ({x:g}, {y:g}) is outside {name} [0, {width:g}] x [0, {height:g}]")
    return scenarios


def run_sweep(
    spec: SweepSpec,
    out: Path,
    workers: int | None = None,
    address: str | None = None,
    serial: bool = False,
    retry_failed: bool = False,
    progress: Callable[[int, int, int], None] | None = None,
    log: Callable[[str], None] | None = None,
) -> SweepReport:
    """Run the sweep into ``out`` (the module docstring). ``workers``: tasks in flight (default: the
    CPUs of the Ray cluster, the machine's cores locally); ``progress(done, total, failed)`` after
    each run of those to do (and once before the first); ``log``: lines for a person (the warm-up)."""
    start = time.perf_counter()
    runs = spec.runs()
    scenarios = check_scenarios(spec)
    digests = {name: scenario_digest(s) for name, s in scenarios.items()}
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SweepError(f"--out: cannot create {out}: {error.strerror}") from None
    path = out / RESULTS
    old = read_rows(path)
    if not serial:
        _require_ray()
    version = code_version()
    keys = {run.key for run in runs}
    existing = {row["run_key"]: row for row in old if row.get("run_key") in keys}
    others = [row for row in old if row.get("run_key") not in keys]
    todo: list[RunSpec] = []
    replaced = 0
    for run in runs:
        row = existing.get(run.key)
        done = (
            row is not None
            and row.get("code_version") == version
            and row.get("scenario_digest") == digests[run.scenario]
            and (row.get("error") is None or not retry_failed)
        )
        if done:
            continue
        replaced += row is not None
        todo.append(run)
    (out / SPEC_FILE).write_text(
        json.dumps({**spec.as_dict(), "code_version": version}, indent=2) + "\n", encoding="utf-8"
    )
    fresh: dict[str, dict[str, Any]] = {}
    failed = 0

    def take(row: dict[str, Any]) -> None:
        nonlocal failed
        fresh[row["run_key"]] = row
        failed += row.get("error") is not None
        ordered = [fresh.get(run.key) or existing.get(run.key) for run in runs]
        write_rows(path, others + [r for r in ordered if r is not None])
        if progress is not None:
            progress(len(fresh), len(todo), failed)

    if progress is not None:
        progress(0, len(todo), 0)
    if todo:
        if serial:
            for run in todo:
                take(execute(run, version))
        else:
            _run_on_ray(todo, version, workers, address, take, log)
    rows = [
        fresh.get(run.key) or existing[run.key] for run in runs if run.key in fresh or run.key in existing
    ]
    return SweepReport(
        runs=len(runs),
        skipped=len(runs) - len(todo),
        ran=len(fresh),
        failed=failed,
        replaced=replaced,
        wall_time=time.perf_counter() - start,
        path=path,
        rows=rows,
    )


def _require_ray() -> None:
    try:
        import ray  # noqa: F401
    except ImportError:
        raise SweepError(INSTALL_HINT) from None


def _warm_up(log: Callable[[str], None] | None) -> None:
    """Compile the loop's numba kernels once here when their cache is missing or stale, so that the
    local workers load them instead of each compiling them."""
    from server.warmup import uncached_kernels, warm_up

    todo = uncached_kernels()
    if todo:
        if log is not None:
            log(f"compiling {len(todo)} numba kernels once, before the workers start (cached afterwards)...")
        warm_up()


_OWN_TOKEN: list[str] = []  # the token start_local_ray put in the environment, if it did
RAY_OPTIONS: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "logging_level": "warning"}


def start_local_ray(cpus: int) -> str:
    """``ray.init`` of a local Ray of ``cpus`` CPUs, as a sweep starts it (the module docstring):
    no dashboard, no usage report, its files in a new temporary directory, whose path it returns
    (for :func:`stop_ray`)."""
    import ray

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report to send anywhere
    if not any(name in os.environ for name in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")):
        # Ray's token authentication stays on, with a token of this Ray's own instead of one
        # written to ~/.ray for every later cluster
        os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
        _OWN_TOKEN.append(os.environ["RAY_AUTH_TOKEN"])
    temp_dir = tempfile.mkdtemp(prefix="spinoza-ray-")
    ray.init(num_cpus=cpus, _temp_dir=temp_dir, **RAY_OPTIONS)
    return temp_dir


def stop_ray(temp_dir: str | None) -> None:
    """``ray.shutdown``, and the local Ray's temporary directory removed."""
    import ray

    ray.shutdown()
    if temp_dir is not None:
        shutil.rmtree(temp_dir, ignore_errors=True)
    while _OWN_TOKEN:
        if os.environ.get("RAY_AUTH_TOKEN") == _OWN_TOKEN.pop():
            del os.environ["RAY_AUTH_TOKEN"]


def _run_on_ray(
    todo: Sequence[RunSpec],
    version: str,
    workers: int | None,
    address: str | None,
    take: Callable[[dict[str, Any]], None],
    log: Callable[[str], None] | None,
) -> None:
    """The runs as Ray tasks, at most ``workers`` in flight, each row handed to ``take`` as it
    finishes (the module docstring for how Ray is started)."""
    import ray

    started = not ray.is_initialized()
    temp_dir: str | None = None
    if started:
        if address is None:
            _warm_up(log)
            temp_dir = start_local_ray(workers or os.cpu_count() or 1)
        else:
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            ray.init(address=address, **RAY_OPTIONS)
    try:
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        task = ray.remote(num_cpus=1)(_execute_task)
        pending: dict[Any, RunSpec] = {}
        queue = list(todo)
        try:
            while queue or pending:
                while queue and len(pending) < limit:
                    run = queue.pop(0)
                    pending[task.remote(run, version)] = run
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    run = pending.pop(ref)
                    try:
                        row = ray.get(ref)
                    except Exception as error:  # the worker died (after Ray's retries): the run failed
                        row = make_row(run, None, error_excerpt(error), version, None, 0.0)
                    take(row)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            stop_ray(temp_dir)


def describe(report: SweepReport) -> str:
    """One line on how the sweep went, for a person."""
    ran = f"{report.ran} run now" + (
        f" ({report.failed} failed: see the error column)" if report.failed else ""
    )
    parts = [ran, f"{report.skipped} done before and skipped"]
    if report.replaced:
        parts.append(f"{report.replaced} rows of other code or scenario content run again")
    return f"sweep: {report.runs} runs: " + ", ".join(parts) + f"; {report.wall_time:.1f} s; {report.path}"


def print_line(text: str) -> None:
    print(text, file=sys.stderr, flush=True)
