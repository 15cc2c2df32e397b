"""The report of a sweep and of a run: one self-contained HTML page (``spinoza report``).

:func:`build_report` reads a sweep's table (``DIR/results.parquet``, :mod:`spinoza.sweep`) and, with
a run's directory (``spinoza run --out RUNDIR``), that run's figure data, and writes one HTML page
whose figures are PNG images drawn by matplotlib (Agg) and embedded as ``data:`` URIs: no file,
script, style sheet or font is fetched, so the page reads the same offline.

**The comparison** (from the table; failed runs are listed apart and left out of every number):

* per variant (the sensor, with the ``--set`` parameters when the sweep had any) and world, the mean
  and its 95 % interval over seeds (Student's t with n - 1 degrees of freedom: ``mean +- t * s /
  sqrt(n)``; no interval from a single run) of the metrics :data:`METRICS`: map accuracy, false free
  cells, the explored fraction at the end, time and distance to explore (over the runs that
  finished, with at least :data:`FINISHED_EXPLORED` explored: how many did is said beside it),
  collisions, the share of thin obstacles blocked (:func:`spinoza.metrics.thin_obstacles`; worlds
  without any have none) and the faces held by kind (:func:`spinoza.metrics.faces_blocked`);
* the explored fraction over time per variant and world: the mean with its 95 % band, each run's
  series held at its last value after the run ended;
* trinocular (``stereo``) against ``binocular`` on every world both ran: the paired difference per
  seed (same world, seed and parameters) with its 95 % interval;
* a headline table over all runs of each variant (worlds pooled);
* a short text generated from those numbers (:func:`findings`): which variant maps most accurately,
  how the false free cells compare, trinocular against binocular per world, where stereo loses
  against the other sensors (the paired differences whose interval excludes 0, largest first), how
  many runs finished exploring, collisions and thin obstacles.

**The paper's Figures 3-12** (from a run's directory): the raw and the corrected (rectified) image,
the depth image, the planar map, the occupancy grid, Manhattan against chamfer distance (the
paper's Figure 8 is a diagram; ours computes both from one cell), the distance labelling (the
costmap's chamfer distance to the nearest blocked cell), the cost field with the path, exploration
in progress (the map at about 1/3 and 2/3 of the run with the path driven so far) and at its end.
``spinoza run --out`` writes what they need (:func:`write_figure_data`): ``figures.npz`` (arrays)
and ``figures.json`` (units and geometry), ``planar.csv`` (the last planar map) and
``progress_1.png``, ``progress_2.png`` (the map in progress).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from spinoza import imageio
from spinoza.mapping import grid as grids
from spinoza.mapping.inflation import obstacle_distance

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from spinoza.experiment import Episode, Snapshot

CONFIDENCE = 0.95
FIGURE_DATA = "figures.npz"
FIGURE_META = "figures.json"
PLANAR_CSV = "planar.csv"
PROGRESS_SHARES = (1 / 3, 2 / 3)  # of the run's simulated time: the maps of exploration in progress
RESULTS = "results.parquet"
DEPTH_SHOWN = 6.0  # m: the depth image's grey scale ends here (nearer is lighter, as the paper's)
CLEARANCE_SHOWN = 2.0  # m: the distance labelling's colours end here
DPI = 100
TRINOCULAR, BINOCULAR = "stereo", "binocular"
MAX_ERROR_SHOWN = 300  # characters of a failed run's error in the table of failures


class ReportError(ValueError):
    """Bad report input; the message names the argument."""


@dataclass(frozen=True)
class Metric:
    """A compared metric: its table ``column``, ``label`` and ``unit`` (for axes and tables), the
    ``short`` unit written after a number (empty for a share), whether ``higher`` is better, the
    ``digits`` it is shown with and its ``upper`` bound (1 for a share; every metric is >= 0)."""

    column: str
    label: str
    unit: str
    short: str
    higher: bool
    digits: int
    upper: float | None = None


SHARE = "share of reachable free cells"
METRICS = (
    Metric("map_accuracy", "map accuracy", "share of known cells right", "", True, 3, 1.0),
    Metric("false_free_cells", "false free cells", "cells", " cells", False, 1),
    Metric("explored_fraction", "explored fraction at the end", SHARE, "", True, 3, 1.0),
    Metric("completion_time", "time to explore", "s simulated", " s", False, 0),
    Metric("completion_distance", "distance to explore", "m", " m", False, 1),
    Metric("collisions", "collisions", "contacts per run", " contacts", False, 2),
    Metric("thin_obstacles_blocked", "thin obstacles blocked", "share of solids < 0.1 m", "", True, 3, 1.0),
    Metric("table_top_faces_blocked", "table tops held", "share of face cells blocked", "", True, 3, 1.0),
    Metric("blank_faces_blocked", "blank faces held", "share of face cells blocked", "", True, 3, 1.0),
    Metric("textured_faces_blocked", "textured faces held", "share of face cells blocked", "", True, 3, 1.0),
)


# -- statistics -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Interval:
    """The mean of ``n`` values and the half-width ``half`` of its 95 % interval (NaN for n < 2)."""

    n: int
    mean: float
    half: float

    def text(self, digits: int) -> str:
        if self.n == 0:
            return "n/a"
        if self.n == 1 or not math.isfinite(self.half):
            return f"{self.mean:.{digits}f} (1 run)"
        return f"{self.mean:.{digits}f} ± {self.half:.{digits}f}"

    @property
    def excludes_zero(self) -> bool:
        return self.n >= 2 and math.isfinite(self.half) and abs(self.mean) > self.half


def interval(values: Iterable[Any]) -> Interval:
    """Mean and 95 % Student-t interval of the finite numbers among ``values`` (None, NaN skipped)."""
    from scipy import stats

    finite = [float(v) for v in values if v is not None and _finite(v)]
    n = len(finite)
    if n == 0:
        return Interval(0, math.nan, math.nan)
    mean = float(np.mean(finite))
    if n < 2:
        return Interval(1, mean, math.nan)
    spread = float(np.std(finite, ddof=1))
    half = float(stats.t.ppf(0.5 + CONFIDENCE / 2, n - 1)) * spread / math.sqrt(n)
    return Interval(n, mean, half)


def _finite(value: Any) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


# -- the table ------------------------------------------------------------------------------------


def load_results(path: Path) -> list[dict[str, Any]]:
    """The rows of a sweep's table: ``path`` a sweep directory or its ``results.parquet``."""
    table = path / RESULTS if path.is_dir() else path
    if not table.is_file():
        raise ReportError(f"DIR: no {RESULTS} in {path} (write one with spinoza sweep --out {path})")
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise ReportError("pyarrow is not installed: pip install -e '.[sweep]'") from None
    try:
        rows = pq.read_table(table).to_pylist()
    except Exception as error:  # pyarrow's errors: a broken or foreign file
        raise ReportError(f"DIR: {table} is not a readable Parquet table: {error}") from None
    for needed in ("run_key", "scenario", "sensor", "seed", "error"):
        if rows and needed not in rows[0]:
            raise ReportError(f"DIR: {table} has no {needed!r} column: not a spinoza sweep table")
    return list(rows)


def variant(row: Mapping[str, Any]) -> str:
    """A row's variant: its sensor, with its parameters when it has any (``stereo grid.update=paper``)."""
    params = json.loads(row.get("params") or "{}")
    if not params:
        return str(row["sensor"])
    return str(row["sensor"]) + " " + ", ".join(f"{k}={v}" for k, v in sorted(params.items()))


FINISHED_EXPLORED = 0.9
"""An exploration counts as finished only when it ended done with at least this share explored: a
robot whose own map walls it in (a sonar's arcs across a corridor) ends "explored" having seen 4 %."""


def finished_fairly(row: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``row`` whose time and distance to explore are None unless the run finished
    (:data:`FINISHED_EXPLORED`; a goal task finishes when it reaches the goal)."""
    out = dict(row)
    explored = out.get("explored_fraction")
    enough = explored is not None and _finite(explored) and float(explored) >= FINISHED_EXPLORED
    walled_in = out.get("task") != "goal" and not enough
    if walled_in:
        out["completion_time"] = out["completion_distance"] = None
    return out


@dataclass
class Results:
    """A sweep's rows split for the report: ``ok`` (no error) and ``failed``; the worlds and the
    variants in the order they first appear."""

    ok: list[dict[str, Any]]
    failed: list[dict[str, Any]]
    worlds: list[str]
    variants: list[str]

    @classmethod
    def of(cls, rows: Sequence[Mapping[str, Any]]) -> Results:
        ok = [finished_fairly(r) for r in rows if r.get("error") is None]
        failed = [dict(r) for r in rows if r.get("error") is not None]
        worlds = list(dict.fromkeys(str(r["scenario"]) for r in rows))
        variants = list(dict.fromkeys(variant(r) for r in rows))
        return cls(ok, failed, worlds, variants)

    def runs(self, world: str | None = None, of: str | None = None) -> list[dict[str, Any]]:
        return [
            r
            for r in self.ok
            if (world is None or r["scenario"] == world) and (of is None or variant(r) == of)
        ]

    def stat(self, metric: str, world: str | None = None, of: str | None = None) -> Interval:
        return interval(r.get(metric) for r in self.runs(world, of))

    @property
    def task_label(self) -> str:
        tasks = {r.get("task") for r in self.ok}
        return "time to reach the goal" if tasks == {"goal"} else "time to explore"

    def paired(self, metric: str, world: str, a: str, b: str) -> Interval:
        """The paired difference ``a - b`` of ``metric`` over the seeds (and parameters) both ran on
        ``world``; ``a`` and ``b`` are sensors."""

        def key(r: Mapping[str, Any]) -> tuple[Any, ...]:
            return (r["seed"], r.get("params") or "{}")

        first = {key(r): r.get(metric) for r in self.runs(world) if r["sensor"] == a}
        second = {key(r): r.get(metric) for r in self.runs(world) if r["sensor"] == b}
        diffs = [
            float(x) - float(y)
            for k, x in first.items()
            if (y := second.get(k)) is not None and x is not None and _finite(x) and _finite(y)
        ]
        return interval(diffs)

    def sensors(self) -> list[str]:
        return list(dict.fromkeys(str(r["sensor"]) for r in self.ok))


def _metric_label(metric: Metric, results: Results) -> str:
    return results.task_label if metric.column == "completion_time" else metric.label


# -- the generated text ---------------------------------------------------------------------------


def _ranked(results: Results, metric: Metric) -> list[tuple[str, Interval]]:
    stats = [(v, results.stat(metric.column, of=v)) for v in results.variants]
    stats = [(v, s) for v, s in stats if s.n]
    return sorted(stats, key=lambda item: -item[1].mean if metric.higher else item[1].mean)


def findings(results: Results) -> list[str]:
    """What the numbers say, as sentences computed from the table (the module docstring)."""
    out: list[str] = []
    n_ok, n_failed = len(results.ok), len(results.failed)
    seeds = sorted({r["seed"] for r in results.ok + results.failed if r.get("seed") is not None})
    limits = sorted({float(r["max_sim_time"]) for r in results.ok + results.failed})
    limit_text = " or ".join(f"{v:g}" for v in limits)
    out.append(
        f"{n_ok + n_failed} runs: {len(results.worlds)} worlds ({', '.join(results.worlds)}) x "
        f"{len(seeds)} seeds x {len(results.variants)} variants ({', '.join(results.variants)}), "
        f"each up to {limit_text} s simulated"
        + (f"; {n_failed} failed and are left out of every number below." if n_failed else "; none failed.")
    )
    if not results.ok:
        return out
    accuracy = METRICS[0]
    ranked = _ranked(results, accuracy)
    if ranked:
        listing = ", ".join(f"{v} {s.text(3)}" for v, s in ranked)
        best, best_stat = ranked[0]
        sentence = (
            f"Map accuracy over all runs (mean ± 95 % interval): {listing}. "
            f"{best[:1].upper()}{best[1:]} maps most accurately"
        )
        if len(ranked) > 1:
            second, second_stat = ranked[1]
            overlap = not (
                math.isfinite(best_stat.half)
                and math.isfinite(second_stat.half)
                and best_stat.mean - best_stat.half > second_stat.mean + second_stat.half
            )
            sentence += (
                f", though its interval overlaps {second}'s" if overlap else f", clearly ahead of {second}"
            )
        out.append(sentence + ".")
    free = _ranked(results, METRICS[1])
    if free:
        out.append(
            "False free cells per run (called clear, truly blocked: the dangerous error): "
            + ", ".join(f"{v} {s.text(1)}" for v, s in free)
            + "."
        )
    out.extend(_trinocular_findings(results))
    out.extend(_stereo_losses(results))
    out.extend(_exploration_findings(results))
    collisions = [(v, results.stat("collisions", of=v)) for v in results.variants]
    if all(s.n == 0 or s.mean == 0 for _, s in collisions):
        out.append("No run collided.")
    else:
        out.append("Collisions per run: " + ", ".join(f"{v} {s.text(2)}" for v, s in collisions if s.n) + ".")
    thin_worlds = [w for w in results.worlds if results.stat("thin_obstacles_blocked", world=w).n]
    if thin_worlds:
        parts = [f"{v} {s.text(2)}" for v, s in _ranked(results, METRICS[6])]
        out.append(
            f"Thin obstacles (solids under 0.1 m across) stand in {', '.join(thin_worlds)}; "
            f"the share the final map blocks: {', '.join(parts)}."
        )
    else:
        out.append("No world of this sweep has thin obstacles (solids under 0.1 m across).")
    out.extend(_weak_spot_findings(results))
    return out


WEAK_SPOTS = tuple(m for m in METRICS if m.column.endswith("_blocked"))
"""The hard things each sensor may miss: thin obstacles, table tops, blank and textured faces."""


def _weak_spot_findings(results: Results) -> list[str]:
    """Per hard thing (:data:`WEAK_SPOTS`) the worlds have, the sensor that holds least of it."""
    out = []
    for metric in WEAK_SPOTS:
        ranked = [(v, s) for v, s in _ranked(results, metric) if s.n]
        if len(ranked) < 2:
            continue
        (best, best_stat), (worst, worst_stat) = ranked[0], ranked[-1]
        if round(best_stat.mean, 3) == round(worst_stat.mean, 3):  # no variant holds less, as shown
            out.append(
                f"{metric.label[:1].upper()}{metric.label[1:]} ({metric.unit}, over the worlds that have "
                f"them): every variant holds the same, {best_stat.text(3)}."
            )
            continue
        out.append(
            f"{metric.label[:1].upper()}{metric.label[1:]} ({metric.unit}, over the worlds that have them): "
            f"{worst} holds least, {worst_stat.text(3)}, against {best}'s {best_stat.text(3)}."
        )
    return out


def weak_spots_figure(results: Results) -> Figure:
    """One group per hard thing (:data:`WEAK_SPOTS`), a bar per variant: the share its maps hold,
    mean over the runs on worlds that have the thing, with its 95 % interval."""
    fig = _figure(11, 3.6)
    ax = fig.subplots()
    colours = _colours(len(results.variants))
    width = 0.8 / max(len(results.variants), 1)
    x = np.arange(len(WEAK_SPOTS))
    for i, v in enumerate(results.variants):
        stats = [results.stat(m.column, of=v) for m in WEAK_SPOTS]
        means = np.array([st.mean if st.n else 0.0 for st in stats])
        halves = np.array([st.half if st.n > 1 else 0.0 for st in stats])
        low, high = np.minimum(halves, means), np.minimum(halves, 1.0 - means)
        pos = x - 0.4 + width * (i + 0.5)
        ax.bar(pos, means, width, yerr=[low, high], color=colours[i], label=v, capsize=3)
        for p, st in zip(pos, stats, strict=True):
            if st.n == 0:
                ax.text(p, 0, "n/a", ha="center", va="bottom", fontsize=7, rotation=90)
    ax.set_xticks(x, [m.label for m in WEAK_SPOTS])
    ax.set_ylim(0, 1)
    ax.set_ylabel("share held blocked in the final map")
    ax.set_xlabel("what the world holds")
    fig.legend(fontsize=8, title="variant", loc="outside right upper")  # beside the bars, never over them
    return fig


def _trinocular_findings(results: Results) -> list[str]:
    out: list[str] = []
    sensors = results.sensors()
    if TRINOCULAR not in sensors or BINOCULAR not in sensors:
        return out
    for world in results.worlds:
        acc = results.paired("map_accuracy", world, TRINOCULAR, BINOCULAR)
        if acc.n == 0:
            continue
        tri = results.stat("map_accuracy", world, TRINOCULAR)
        bi = results.stat("map_accuracy", world, BINOCULAR)
        ff_tri = results.stat("false_free_cells", world, TRINOCULAR)
        ff_bi = results.stat("false_free_cells", world, BINOCULAR)
        if acc.excludes_zero:
            verdict = "trinocular maps more accurately" if acc.mean > 0 else "binocular maps more accurately"
        else:
            verdict = "no clear difference in accuracy"
        out.append(
            f"On {world}, trinocular stereo's map accuracy is {tri.mean:.3f} against binocular's "
            f"{bi.mean:.3f} (paired difference {acc.text(3)} over {acc.n} seeds: {verdict}); false free "
            f"cells {ff_tri.mean:.1f} against {ff_bi.mean:.1f}."
        )
    return out


def _stereo_losses(results: Results) -> list[str]:
    """Where trinocular stereo does worse than another sensor: the paired differences."""
    sensors = results.sensors()
    others = [s for s in sensors if s != TRINOCULAR]
    if TRINOCULAR not in sensors or not others:
        return []
    losses: list[tuple[float, str, bool]] = []
    for world in results.worlds:
        for other in others:
            for metric in METRICS:
                diff = results.paired(metric.column, world, TRINOCULAR, other)
                if diff.n == 0 or diff.mean == 0:
                    continue
                worse = diff.mean < 0 if metric.higher else diff.mean > 0
                if not worse:
                    continue
                ours = results.stat(metric.column, world, TRINOCULAR)
                theirs = results.stat(metric.column, world, other)
                scale = max(abs(theirs.mean), abs(ours.mean), 1e-9)
                label = _metric_label(metric, results)
                text = (
                    f"on {world}, {label} {ours.mean:.{metric.digits}f} against {other}'s "
                    f"{theirs.mean:.{metric.digits}f}{metric.short} (paired difference "
                    f"{diff.text(metric.digits)})"
                )
                losses.append((abs(diff.mean) / scale, text, diff.excludes_zero))
    clear = sorted((item for item in losses if item[2]), key=lambda item: -item[0])
    if clear:
        shown = [text for _, text, _ in clear[:5]]
        more = f" (and {len(clear) - 5} more)" if len(clear) > 5 else ""
        return [
            "Where stereo loses (paired differences whose 95 % interval excludes 0, largest first): "
            + "; ".join(shown)
            + more
            + "."
        ]
    if losses:
        _, text, _ = max(losses, key=lambda item: item[0])
        return [
            f"Stereo is not clearly worse than {', '.join(others)} anywhere: every paired difference's "
            f"95 % interval includes 0; its largest gap: {text}."
        ]
    return [f"Stereo does no worse than {', '.join(others)} on any compared metric of any world."]


def _exploration_findings(results: Results) -> list[str]:
    finished = [r for r in results.ok if r.get("completion_time") is not None]
    label = results.task_label
    if not finished:
        limits = sorted({float(r["max_sim_time"]) for r in results.ok})
        return [
            f"No run finished within its {' or '.join(f'{v:g}' for v in limits)} s, so there is no "
            f"{label} to compare: the explored fraction over time and at the end compares them instead."
        ]
    parts = []
    for v in results.variants:
        runs = results.runs(of=v)
        done = [r for r in runs if r.get("completion_time") is not None]
        stat = interval(r["completion_time"] for r in done)
        parts.append(f"{v} {stat.text(0)} s ({len(done)} of {len(runs)} finished)")
    return [f"{len(finished)} of {len(results.ok)} runs finished; {label}: " + ", ".join(parts) + "."]


# -- figures --------------------------------------------------------------------------------------


def _figure(width: float, height: float) -> Figure:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=DPI, layout="constrained")


def png_data(figure: Figure) -> str:
    """The figure as a base64 PNG."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _colours(count: int) -> list[Any]:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % 10) for i in range(count)]


def comparison_figure(results: Results) -> Figure:
    """One panel per metric: a bar per world and variant, its 95 % interval as an error bar."""
    cols = 2
    rows = math.ceil(len(METRICS) / cols)
    fig = _figure(11, 3.0 * rows)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    colours = _colours(len(results.variants))
    width = 0.8 / max(len(results.variants), 1)
    x = np.arange(len(results.worlds))
    for ax, metric in zip(axes, METRICS, strict=False):
        for i, v in enumerate(results.variants):
            stats = [results.stat(metric.column, w, v) for w in results.worlds]
            means = np.array([s.mean if s.n else np.nan for s in stats])
            halves = np.array([s.half if s.n > 1 else 0.0 for s in stats])
            means0 = np.nan_to_num(means)
            # the interval as drawn stops at the metric's bounds (every metric is >= 0)
            low = np.minimum(halves, means0)
            high = halves if metric.upper is None else np.minimum(halves, metric.upper - means0)
            pos = x - 0.4 + width * (i + 0.5)
            ax.bar(pos, means0, width, yerr=[low, high], color=colours[i], label=v, capsize=3)
            for p, s in zip(pos, stats, strict=True):
                if s.n == 0:
                    ax.text(p, 0, "n/a", ha="center", va="bottom", fontsize=7, rotation=90)
        _, top = ax.get_ylim()
        ax.set_ylim(0, metric.upper if metric.upper is not None and top <= metric.upper else max(top, 1e-6))
        if top <= 0.05 and metric.upper is None:
            ax.set_ylim(0, 1)  # nothing above 0 to show: a readable axis
        ax.set_title(_metric_label(metric, results))
        ax.set_ylabel(metric.unit)
        ax.set_xticks(x, results.worlds, rotation=20, ha="right")  # long world names side by side
        ax.set_xlabel("world")
    for ax in axes[len(METRICS) :]:
        ax.set_axis_off()
    fig.legend(*axes[0].get_legend_handles_labels(), fontsize=8, title="variant", loc="outside right upper")
    return fig


def series_grid(rows: Sequence[Mapping[str, Any]], step: float) -> tuple[np.ndarray, np.ndarray]:
    """(times float[T] s, explored float[N, T]): each run's explored fraction on a common grid of
    times ``step`` apart, held at its last sample before each time (and after its end)."""
    end = max(float(r["max_sim_time"]) for r in rows)
    times = np.arange(0.0, end + 1e-9, step)
    out = np.full((len(rows), len(times)), np.nan)
    for i, r in enumerate(rows):
        t = np.asarray(r.get("explored_over_time_t") or [], dtype=float)
        e = np.asarray(r.get("explored_over_time") or [], dtype=float)
        if t.size == 0:
            continue
        index = np.searchsorted(t, times + 1e-9, side="right") - 1
        out[i] = np.where(index >= 0, e[np.clip(index, 0, None)], np.nan)
    return times, out


def explored_figure(results: Results, step: float) -> Figure:
    """The explored fraction over time per world (a panel each) and variant: mean and 95 % band."""
    from scipy import stats

    cols = min(len(results.worlds), 3)
    rows = math.ceil(len(results.worlds) / cols)
    fig = _figure(4.2 * cols, 3.2 * rows)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    colours = _colours(len(results.variants))
    for ax, world in zip(axes, results.worlds, strict=False):
        for i, v in enumerate(results.variants):
            runs = results.runs(world, v)
            if not runs:
                continue
            times, values = series_grid(runs, step)
            n = np.sum(np.isfinite(values), axis=0)
            with np.errstate(invalid="ignore"), _Quiet():
                mean = np.nanmean(values, axis=0)
                spread = np.nanstd(values, axis=0, ddof=1) if len(runs) > 1 else np.zeros_like(mean)
            half = np.where(
                n > 1,
                stats.t.ppf(0.5 + CONFIDENCE / 2, np.maximum(n - 1, 1)) * spread / np.sqrt(np.maximum(n, 1)),
                0.0,
            )
            ax.plot(times, mean, color=colours[i], label=f"{v} (n={len(runs)})")
            ax.fill_between(times, mean - half, mean + half, color=colours[i], alpha=0.2, linewidth=0)
        ax.set_title(world)
        ax.set_xlabel("simulated time (s)")
        ax.set_ylabel("explored fraction")
        ax.set_ylim(0, 1)
        ax.legend(fontsize=8)
    for ax in axes[len(results.worlds) :]:
        ax.set_axis_off()
    return fig


class _Quiet:
    """Silence numpy's RuntimeWarnings of empty slices (a time no run reached)."""

    def __enter__(self) -> None:
        import warnings

        self._catch = warnings.catch_warnings()
        self._catch.__enter__()
        warnings.simplefilter("ignore", category=RuntimeWarning)

    def __exit__(self, *exc: Any) -> None:
        self._catch.__exit__(*exc)


def trinocular_figure(results: Results) -> Figure:
    """Per metric, the paired difference trinocular - binocular on each world, with its interval."""
    cols = 2
    rows = math.ceil(len(METRICS) / cols)
    fig = _figure(11, 2.8 * rows)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    x = np.arange(len(results.worlds))
    for ax, metric in zip(axes, METRICS, strict=False):
        diffs = [results.paired(metric.column, w, TRINOCULAR, BINOCULAR) for w in results.worlds]
        means = np.array([d.mean if d.n else 0.0 for d in diffs])
        halves = np.array([d.half if d.n > 1 else 0.0 for d in diffs])
        better = [(m > 0) == metric.higher for m in means]
        colours = ["tab:green" if b else "tab:red" for b in better]
        ax.bar(x, means, 0.6, yerr=halves, color=colours, capsize=3)
        for p, d in zip(x, diffs, strict=True):
            if d.n == 0:
                ax.text(p, 0, "n/a", ha="center", va="bottom", fontsize=7)
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.set_title(f"{_metric_label(metric, results)}: trinocular - binocular")
        ax.set_ylabel(f"difference ({metric.short.strip() or 'share'})")
        ax.set_xticks(x, results.worlds, rotation=20, ha="right")  # long world names side by side
        ax.set_xlabel("world")
    for ax in axes[len(METRICS) :]:
        ax.set_axis_off()
    return fig


# -- the run's figure data and figures ------------------------------------------------------------


def write_figure_data(out: Path, episode: Episode) -> list[str]:
    """Write what :func:`run_figures` draws the paper's Figures 3-12 from into ``out`` (the module
    docstring); the names written."""
    sim, agent = episode.sim, episode.agent
    truth, last = sim.truth, agent.last
    arrays: dict[str, np.ndarray] = {
        "grid": np.asarray(agent.grid.values),
        "classes": agent.classes(),
        "clearance": np.asarray(agent.costmap.clearance, dtype=np.float32),
        "path": np.asarray(agent.path_world, dtype=np.float64).reshape(-1, 2),
        "trajectory": np.asarray(episode.trajectory, dtype=np.float64).reshape(-1, 10),
    }
    cost = agent.cost_field()
    if cost is not None:
        arrays["cost"] = np.asarray(cost, dtype=np.float64)
    if truth is not None:
        arrays["raw_ref"] = np.asarray(truth.frame.images["ref"])
        arrays["depth_true"] = np.asarray(truth.depth["ref"], dtype=np.float32)
    if last is not None:
        rectified = last.images.get("ref") if last.images else None
        if rectified is None and truth is not None and sim.calibration is None:
            rectified = truth.frame.images["ref"]  # the ideal rig renders rectified images
        if rectified is not None:
            arrays["rectified_ref"] = np.asarray(rectified)
        if last.stereo is not None:
            arrays["disparity"] = np.asarray(last.stereo.disparity, dtype=np.float32)
        planar = last.planar
        for name in ("bearing", "range", "range_near", "range_far"):
            arrays[f"planar_{name}"] = np.asarray(getattr(planar, name), dtype=np.float64)
        arrays["planar_valid"] = np.asarray(planar.valid, dtype=bool)
    end = sim.time
    chosen: list[Snapshot] = []
    for share in PROGRESS_SHARES:
        if episode.snapshots:
            snap = min(episode.snapshots, key=lambda s: abs(s.time - share * end))
            if not chosen or snap.time != chosen[-1].time:
                chosen.append(snap)
    written = [FIGURE_DATA, FIGURE_META]
    if chosen:
        final = agent.grid  # the map grows: each snapshot laid over the last grid's cells
        progress = [
            grids.placed(s.values, s.origin, final.resolution, final.shape, grids.INITIAL_VALUE, final.origin)
            for s in chosen
        ]
        arrays["progress_values"] = np.stack(progress)
        arrays["progress_times"] = np.array([s.time for s in chosen])
        arrays["progress_explored"] = np.array([s.explored for s in chosen])
        for i, values in enumerate(progress, start=1):
            picture = grids.to_png(grids.OccupancyGrid(values, final.resolution, final.origin))
            imageio.write_png(out / f"progress_{i}.png", picture)
            written.append(f"progress_{i}.png")
    np.savez_compressed(out / FIGURE_DATA, **arrays)  # type: ignore[arg-type]
    geometry = sim.spec.rig.geometry
    planner = agent.stages.planner
    meta = {
        "scenario": episode.scenario.name,
        "sensor": episode.spec.sensor,
        "task": episode.spec.task,
        "status": str(agent.status),
        "sim_time": round(end, 3),
        "raw_rig": sim.calibration is not None,
        "resolution": agent.grid.resolution,
        "origin": list(agent.grid.origin),
        "size": list(episode.scenario.size),
        "robot_radius": episode.scenario.robot.radius,
        "goal": None if agent.goal is None else list(agent.goal),
        "geometry": {
            "fx": geometry.fx,
            "fy": geometry.fy,
            "cx": geometry.cx,
            "cy": geometry.cy,
            "baseline": geometry.baseline,
            "camera_height": geometry.camera_height,
        },
        "planner": {
            "robot_radius": planner.robot_radius,
            "safe_distance": planner.safe_distance,
            "alpha_max": planner.alpha_max,
        },
    }
    (out / FIGURE_META).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    if last is not None:
        p = last.planar
        with open(out / PLANAR_CSV, "w", encoding="utf-8") as f:
            f.write("column,bearing_rad,range_m,range_near_m,range_far_m,valid\n")
            for c in range(len(p.valid)):
                f.write(
                    f"{c},{p.bearing[c]:.6f},{p.range[c]:.4f},{p.range_near[c]:.4f},"
                    f"{p.range_far[c]:.4f},{int(bool(p.valid[c]))}\n"
                )
        written.append(PLANAR_CSV)
    return written


@dataclass(frozen=True)
class Drawn:
    """One figure of the page: its anchor ``key``, ``title``, ``caption`` and base64 PNG ``png``."""

    key: str
    title: str
    caption: str
    png: str


def _map_axes(ax: Any, meta: Mapping[str, Any]) -> None:
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _grid_image(ax: Any, values: np.ndarray, meta: Mapping[str, Any]) -> None:
    _map_axes(ax, meta)
    ax.imshow(
        255 - values,
        cmap="gray",
        vmin=0,
        vmax=255,
        origin="lower",
        extent=_extent(values.shape, meta),
        interpolation="nearest",
    )


def run_figures(run_dir: Path) -> list[Drawn]:
    """The paper's Figures 3-12 drawn from a run's directory (``spinoza run --out``)."""
    meta_path, data_path = run_dir / FIGURE_META, run_dir / FIGURE_DATA
    if not meta_path.is_file() or not data_path.is_file():
        raise ReportError(
            f"--run: {run_dir} holds no {FIGURE_DATA} and {FIGURE_META} (write them with spinoza run --out)"
        )
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        with np.load(data_path, allow_pickle=False) as npz:
            data = {name: npz[name] for name in npz.files}
    except (OSError, ValueError) as error:
        raise ReportError(f"--run: cannot read {run_dir}'s figure data: {error}") from None
    drawn: list[Drawn] = []
    world = f"{meta['scenario']}, sensor {meta['sensor']}, {meta['sim_time']:g} s simulated, {meta['status']}"
    raw_rig = bool(meta["raw_rig"])
    same = (
        ""
        if raw_rig
        else (
            "This world's rig is the ideal one: it renders rectified images, so the raw and the "
            "corrected image are the same."
        )
    )

    def image(key: str, title: str, caption: str, picture: np.ndarray) -> None:
        fig = _figure(5.2, 4.4)
        ax = fig.subplots()
        ax.imshow(picture, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
        ax.set_xlabel("image column (px)")
        ax.set_ylabel("image row (px)")
        ax.set_title(title)
        drawn.append(Drawn(key, title, caption, png_data(fig)))

    if "raw_ref" in data:
        image(
            "fig3",
            "Figure 3: raw image",
            f"The reference (right) camera's image as rendered ({world}).{same}",
            data["raw_ref"],
        )
    if "rectified_ref" in data:
        image(
            "fig4",
            "Figure 4: corrected image",
            f"The reference image the stereo stage matched: undistorted and rectified.{same}",
            data["rectified_ref"],
        )
    geometry = meta["geometry"]
    fig = _figure(5.6, 4.4)
    ax = fig.subplots()
    import matplotlib

    cmap = matplotlib.colormaps["gray_r"].with_extremes(bad="black")
    if "disparity" in data:
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = geometry["fx"] * geometry["baseline"] / data["disparity"].astype(np.float64)
        depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
        caption = (
            "The stereo depth image of the last frame (Z along the optical axis): nearer is lighter, "
            "black is invalid (rejected by validation or the floor test)."
        )
    else:
        depth = data.get("depth_true", np.full((1, 1), np.nan)).astype(np.float64)
        caption = (
            "This sensor computes no depth image (it is not stereo): the true depth of the reference "
            "camera is shown instead; nearer is lighter."
        )
    shown = ax.imshow(depth, cmap=cmap, vmin=0, vmax=DEPTH_SHOWN, interpolation="nearest")
    fig.colorbar(shown, ax=ax, label="depth (m)")
    ax.set_xlabel("image column (px)")
    ax.set_ylabel("image row (px)")
    ax.set_title("Figure 5: depth image")
    drawn.append(Drawn("fig5", "Figure 5: depth image", caption, png_data(fig)))

    if "planar_range" in data:
        fig = _figure(5.2, 4.8)
        ax = fig.subplots()
        valid = data["planar_valid"]
        bearing, near, far = data["planar_bearing"], data["planar_range_near"], data["planar_range_far"]
        rng = data["planar_range"]
        for b, n, f in zip(bearing[valid], near[valid], far[valid], strict=True):
            ax.plot(
                [-n * math.sin(b), -min(f, 10.0) * math.sin(b)],
                [n * math.cos(b), min(f, 10.0) * math.cos(b)],
                color="tab:blue",
                linewidth=1,
                alpha=0.5,
            )
        ax.scatter(
            -rng[valid] * np.sin(bearing[valid]),
            rng[valid] * np.cos(bearing[valid]),
            s=6,
            color="black",
            label="nearest obstacle per column",
        )
        top = max(float(np.nanmax(rng[valid])) if valid.any() else 1.0, 1.0)
        for ring in range(1, math.ceil(top) + 1):
            angles = np.linspace(-math.pi / 2, math.pi / 2, 60)
            ax.plot(ring * np.sin(angles), ring * np.cos(angles), color="0.8", linewidth=0.6)
        ax.scatter([0], [0], marker="^", color="tab:red", label="robot")
        ax.set_aspect("equal")
        ax.set_xlabel("right of the robot (m)")
        ax.set_ylabel("ahead of the robot (m)")
        ax.set_title("Figure 6: planar map")
        ax.legend(fontsize=8, loc="lower right")
        drawn.append(
            Drawn(
                "fig6",
                "Figure 6: planar map",
                (
                    f"The last frame's planar map: per image column with a reading ({int(valid.sum())} of "
                    f"{len(valid)}), the nearest obstacle and (blue) its range interval; rings every metre."
                ),
                png_data(fig),
            )
        )

    fig = _figure(6.0, 5.0)
    ax = fig.subplots()
    _grid_image(ax, data["grid"], meta)
    ax.set_title("Figure 7: occupancy grid")
    drawn.append(
        Drawn(
            "fig7",
            "Figure 7: occupancy grid",
            f"The occupancy grid at the end ({world}): black is certain obstacle, white clear, grey unknown.",
            png_data(fig),
        )
    )

    fig = _figure(8.0, 3.8)
    left, right = fig.subplots(1, 2)
    size = 21
    centre = size // 2
    rr, cc = np.mgrid[0:size, 0:size]
    manhattan = np.abs(rr - centre) + np.abs(cc - centre)
    source = np.zeros((size, size), dtype=bool)
    source[centre, centre] = True
    chamfer = obstacle_distance(source, 1.0)
    for ax, field, name in (
        (left, manhattan, "Manhattan (4-connected)"),
        (right, chamfer, "chamfer (8-connected: 1 and √2)"),
    ):
        shown = ax.imshow(
            field,
            cmap="viridis",
            origin="lower",
            extent=(-centre - 0.5, centre + 0.5, -centre - 0.5, centre + 0.5),
        )
        ax.contour(
            np.arange(-centre, centre + 1),
            np.arange(-centre, centre + 1),
            field,
            levels=[3, 6, 9],
            colors="white",
            linewidths=0.8,
        )
        ax.set_title(name)
        ax.set_xlabel("cells")
        ax.set_ylabel("cells")
    fig.colorbar(shown, ax=[left, right], label="distance from the centre cell (cells)")
    drawn.append(
        Drawn(
            "fig8",
            "Figure 8: Manhattan and chamfer distance",
            (
                "Distance from one cell: over 4-connected steps (Manhattan, diamonds) and over the "
                "8-connected chamfer steps of 1 and √2 that the planner uses (near-circles); contours at "
                "3, 6 and 9 cells."
            ),
            png_data(fig),
        )
    )

    fig = _figure(6.4, 5.0)
    ax = fig.subplots()
    extent = _extent(data["grid"].shape, meta)
    clearance = np.minimum(data["clearance"].astype(np.float64), CLEARANCE_SHOWN)
    classes = data["classes"]
    clearance[classes == grids.UNKNOWN] = np.nan  # unknown: grey; blocked: black, drawn over it
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.6")
    shown = ax.imshow(
        clearance,
        cmap=cmap,
        origin="lower",
        extent=extent,
        vmin=0,
        vmax=CLEARANCE_SHOWN,
        interpolation="nearest",
    )
    blocked = np.ma.masked_where(classes != grids.BLOCKED, np.ones(classes.shape))
    ax.imshow(blocked, cmap="gray", vmin=0, vmax=2, origin="lower", extent=extent, interpolation="nearest")
    fig.colorbar(
        shown, ax=ax, label=f"distance to the nearest blocked cell (m; {CLEARANCE_SHOWN:g} and more alike)"
    )
    _map_axes(ax, meta)
    ax.set_title("Figure 9: distance from obstacles")
    drawn.append(
        Drawn(
            "fig9",
            "Figure 9: distance labelling",
            "The costmap's chamfer distance o from every cell to the nearest blocked cell (black), on the"
            " known cells (unknown: grey): its ridges are the skeleton the safest paths follow.",
            png_data(fig),
        )
    )

    fig = _figure(6.4, 5.0)
    ax = fig.subplots()
    if "cost" in data:
        cost = data["cost"].astype(np.float64)
        finite = np.isfinite(cost)
        cost[~finite] = np.nan
        top = float(np.nanmax(cost)) if finite.any() else 1.0
        cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.15")
        shown = ax.imshow(
            cost,
            cmap=cmap,
            origin="lower",
            extent=extent,
            vmin=0,
            vmax=max(top, 1e-6),
            interpolation="nearest",
        )
        fig.colorbar(shown, ax=ax, label="wavefront cost d (m, weighted by alpha)")
        caption = (
            "The last wavefront d (0 at the sources: the goal, or every reachable unknown cell when "
            "exploring; dark grey unreachable) and the path the robot follows down it (red)."
        )
    else:
        _grid_image(ax, data["grid"], meta)
        caption = (
            "The run ended with no wavefront (nothing left to plan to): the map is shown with the "
            "last path, if any."
        )
    path = data["path"]
    if len(path):
        ax.plot(path[:, 0], path[:, 1], color="tab:red", linewidth=1.5, label="path")
    trajectory = data["trajectory"]
    if len(trajectory):
        ax.scatter(
            [trajectory[-1, 1]],
            [trajectory[-1, 2]],
            color="white",
            edgecolor="black",
            s=30,
            label="robot",
            zorder=3,
        )
    _map_axes(ax, meta)
    ax.set_title("Figure 10: cost with path")
    ax.legend(fontsize=8, loc="upper right")
    drawn.append(Drawn("fig10", "Figure 10: cost function with path", caption, png_data(fig)))

    if "progress_values" in data:
        count = len(data["progress_values"])
        fig = _figure(5.4 * count, 4.6)
        axes = np.atleast_1d(fig.subplots(1, count))
        for ax, values, t, explored in zip(
            axes, data["progress_values"], data["progress_times"], data["progress_explored"], strict=True
        ):
            _grid_image(ax, values, meta)
            upto = trajectory[trajectory[:, 0] <= t + 1e-9] if len(trajectory) else trajectory
            if len(upto):
                ax.plot(upto[:, 1], upto[:, 2], color="tab:blue", linewidth=1.2)
            ax.set_title(f"t = {t:.0f} s, explored {explored:.2f}")
        drawn.append(
            Drawn(
                "fig11",
                "Figure 11: exploration in progress",
                (
                    "The map at about a third and two thirds of the run, with the path the robot drove "
                    "so far (blue)."
                ),
                png_data(fig),
            )
        )

    fig = _figure(6.0, 5.0)
    ax = fig.subplots()
    _grid_image(ax, data["grid"], meta)
    if len(trajectory):
        ax.plot(trajectory[:, 1], trajectory[:, 2], color="tab:blue", linewidth=1.2)
    ax.set_title(f"Figure 12: end of the run ({meta['status']})")
    ending = (
        "exploration complete: no reachable unknown cell is left"
        if meta["status"] == "explored"
        else f"the run ended {meta['status']} (not a completed exploration)"
    )
    drawn.append(
        Drawn(
            "fig12",
            "Figure 12: end of exploration",
            f"The map at the end, {ending}, with the whole path driven (blue).",
            png_data(fig),
        )
    )
    return drawn


def _extent(shape: tuple[int, ...], meta: Mapping[str, Any]) -> tuple[float, float, float, float]:
    rows, cols = shape[0], shape[1]
    res = float(meta["resolution"])
    ox, oy = meta["origin"]
    return (ox, ox + cols * res, oy, oy + rows * res)


# -- the page -------------------------------------------------------------------------------------

STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1150px; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 2em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #444; max-width: 900px; }
.findings li { margin: 0.4em 0; } .meta { color: #555; font-size: 0.9em; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""


def _esc(value: object) -> str:
    return html.escape(str(value), quote=True)


def _table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    head = "".join(f"<th>{_esc(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{_esc(c)}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _figure_html(drawn: Drawn) -> str:
    return (
        f'<figure id="{_esc(drawn.key)}"><img src="data:image/png;base64,{drawn.png}" '
        f'alt="{_esc(drawn.title)}">'
        f"<figcaption><b>{_esc(drawn.title)}.</b> {_esc(drawn.caption)}</figcaption></figure>"
    )


def headline_rows(results: Results) -> list[list[str]]:
    """Per variant, all worlds pooled: runs (failed), then each metric's mean ± 95 % interval."""
    out = []
    for v in results.variants:
        failed = sum(1 for r in results.failed if variant(r) == v)
        cells = [v, f"{len(results.runs(of=v))} ({failed})"]
        cells += [results.stat(m.column, of=v).text(m.digits) for m in METRICS]
        out.append(cells)
    return out


def _metric_header(results: Results) -> list[str]:
    return [f"{_metric_label(m, results)} ({m.unit})" for m in METRICS]


def sweep_section(results: Results, step: float) -> str:
    """The comparison: findings, tables and figures (the module docstring)."""
    parts = ['<h2 id="findings">What the numbers say</h2><ul class="findings">']
    parts += [f"<li>{_esc(s)}</li>" for s in findings(results)]
    parts.append("</ul>")
    parts.append('<h2 id="headline">Headline: every variant over all its runs</h2>')
    parts.append(_table(["variant", "runs (failed)", *_metric_header(results)], headline_rows(results)))
    parts.append(
        '<p class="meta">Mean ± the half-width of its 95 % interval (Student\'s t over the runs; '
        "worlds pooled, so the interval holds the worlds' spread too). Time and distance to explore "
        "are over the runs that finished (done, with at least 90 % explored).</p>"
    )
    if results.ok:
        parts.append('<h2 id="per-world">Per world and variant, over seeds</h2>')
        rows = []
        for w in results.worlds:
            for v in results.variants:
                runs = results.runs(w, v)
                if runs:
                    rows.append(
                        [w, v, str(len(runs))]
                        + [results.stat(m.column, w, v).text(m.digits) for m in METRICS]
                    )
        parts.append(_table(["world", "variant", "seeds", *_metric_header(results)], rows))
        parts.append(
            _figure_html(
                Drawn(
                    "comparison",
                    "Per world and variant",
                    (
                        "Each bar the mean over seeds, its error bar the 95 % interval (none from a "
                        "single run); n/a: no run had the metric (no thin obstacle in the world, or no run "
                        "finished)."
                    ),
                    png_data(comparison_figure(results)),
                )
            )
        )
        parts.append(
            _figure_html(
                Drawn(
                    "weak-spots",
                    "What each sensor holds of the hard things",
                    (
                        "Thin obstacles: the share of solids under 0.1 m across blocked; table tops, blank "
                        "and textured faces: the share of their face cells (those touching reachable free "
                        "space) blocked. Mean over the runs on the worlds that have each, with its 95 % "
                        "interval; n/a: no world of the sweep has it."
                    ),
                    png_data(weak_spots_figure(results)),
                )
            )
        )
        parts.append(
            _figure_html(
                Drawn(
                    "explored",
                    "Explored fraction over time",
                    (
                        "The share of the reachable free cells the map knows, mean over seeds with its "
                        "95 % band; a run that ended early holds its last value."
                    ),
                    png_data(explored_figure(results, step)),
                )
            )
        )
    sensors = results.sensors()
    if TRINOCULAR in sensors and BINOCULAR in sensors:
        parts.append('<h2 id="trinocular">Trinocular against binocular</h2>')
        rows = []
        for w in results.worlds:
            for m in METRICS:
                d = results.paired(m.column, w, TRINOCULAR, BINOCULAR)
                if d.n == 0:
                    continue
                rows.append(
                    [
                        w,
                        _metric_label(m, results) + f" ({m.unit})",
                        results.stat(m.column, w, TRINOCULAR).text(m.digits),
                        results.stat(m.column, w, BINOCULAR).text(m.digits),
                        d.text(m.digits),
                        str(d.n),
                    ]
                )
        parts.append(
            _table(
                ["world", "metric", "trinocular (stereo)", "binocular", "paired difference", "pairs"], rows
            )
        )
        parts.append(
            _figure_html(
                Drawn(
                    "trinocular-figure",
                    "Trinocular minus binocular",
                    (
                        "The paired difference per world (same seed and parameters), with its 95 % interval; "
                        "green where trinocular is better, red where it is worse."
                    ),
                    png_data(trinocular_figure(results)),
                )
            )
        )
    if results.failed:
        parts.append('<h2 id="failures">Failed runs</h2>')
        rows = [
            [
                r["run_key"],
                r["scenario"],
                str(r.get("seed")),
                r["sensor"],
                r.get("params") or "{}",
                str(r["error"])[:MAX_ERROR_SHOWN],
            ]
            for r in results.failed
        ]
        parts.append(_table(["run key", "scenario", "seed", "sensor", "parameters", "error"], rows))
    return "\n".join(parts)


def build_report(table: Path | None, run_dir: Path | None, series_step: float = 5.0) -> str:
    """The report page as HTML text (the module docstring)."""
    if table is None and run_dir is None:
        raise ReportError("DIR: give a sweep's directory, or a run's with --run")
    body = ["<h1>Spinoza: sweep and run report</h1>"]
    if table is not None:
        rows = load_results(table)
        results = Results.of(rows)
        versions = sorted({str(r.get("code_version")) for r in rows})
        body.append(
            f'<p class="meta">From {_esc(table)}: {len(rows)} rows; '
            f"code version {_esc(', '.join(versions))}.</p>"
        )
        body.append(sweep_section(results, series_step))
    if run_dir is not None:
        drawn = run_figures(run_dir)
        body.append(
            f'<h2 id="run">One run: the paper\'s figures</h2><p class="meta">From {_esc(run_dir)}.</p>'
        )
        body += [_figure_html(d) for d in drawn]
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        "<title>Spinoza report</title>"
        f"<style>{STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )
