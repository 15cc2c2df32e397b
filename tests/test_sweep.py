"""``spinoza sweep``: a small sweep on a local Ray (2 worlds x 2 seeds x 2 sensors, short runs), its
table's rows and columns, resumption, determinism across worker counts, a failing run recorded while
the others complete, and bad input refused before anything runs; the run spec, its key and the
``--set`` parameters (:mod:`spinoza.experiment`)."""

from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path

import pandas as pd
import polars as pl
import pytest
import sweeps

from spinoza import experiment, sweep
from spinoza.agent import AgentConfig
from spinoza.cli import EXIT_BAD_INPUT, EXIT_NOT_COMPLETED, main
from spinoza.experiment import ParamError, RunSpec, apply_params, parse_param

# the columns a user of the table can count on (metrics, spec, series, provenance, timing)
COLUMNS = [
    "run_key",
    "scenario",
    "seed",
    "sensor",
    "task",
    "goal_x",
    "goal_y",
    "max_sim_time",
    "params",
    "world",
    "status",
    "explored_fraction",
    "map_accuracy",
    "false_free_cells",
    "false_obstacle_cells",
    "stereo_density",
    "stereo_bad_pixel_rate",
    "collisions",
    "distance_travelled",
    "sim_time",
    "min_clearance",
    "thin_obstacles",
    "thin_obstacles_blocked",
    "thin_obstacles_blocked_count",
    "completion_time",
    "completion_distance",
    "explored_90_time",
    "trajectory.odometry.ate_rms_m",
    "explored_over_time_t",
    "explored_over_time",
    "code_version",
    "scenario_digest",
    "error",
    "wall_time",
    "real_time_factor",
    "episode_wall_time",
    "finished_at",
    "worker",
]


def table(directory: Path) -> pd.DataFrame:
    return pd.read_parquet(directory / sweep.RESULTS)


def deterministic(frame: pd.DataFrame) -> pd.DataFrame:
    """The columns one spec must give alike (every column but the timing ones), as comparable text."""
    kept = frame.drop(columns=list(sweep.TIMING_COLUMNS))
    return kept.map(lambda v: repr(list(v)) if hasattr(v, "__len__") and not isinstance(v, str) else repr(v))


def test_the_table_has_a_row_per_run_and_the_named_columns() -> None:
    frame = table(sweeps.small_sweep())
    assert len(frame) == 8
    assert set(COLUMNS) <= set(frame.columns), sorted(set(COLUMNS) - set(frame.columns))
    expected = [(w, s, n) for w in sweeps.WORLDS for s in sweeps.SEEDS for n in sweeps.SENSORS]
    assert list(zip(frame.scenario, frame.seed, frame.sensor, strict=True)) == expected  # product order
    assert frame.run_key.is_unique
    assert frame.error.isna().all()
    assert (frame.code_version == experiment.code_version()).all()
    assert (frame.max_sim_time == sweeps.SIM_TIME).all() and (frame.sim_time <= sweeps.SIM_TIME).all()
    assert frame.map_accuracy.between(0, 1).all() and (frame.explored_fraction > 0).all()
    # clutter's thin poles are counted; stripes has none, so its share is null
    clutter, stripes = frame[frame.scenario == "clutter"], frame[frame.scenario == "stripes"]
    assert (clutter.thin_obstacles > 0).all() and clutter.thin_obstacles_blocked.notna().all()
    assert (stripes.thin_obstacles == 0).all() and stripes.thin_obstacles_blocked.isna().all()
    for times, explored, final in zip(
        frame.explored_over_time_t, frame.explored_over_time, frame.explored_fraction, strict=True
    ):
        assert len(times) == len(explored) >= 3 and times[0] == 0.0
        assert list(times) == sorted(times) and times[-1] == pytest.approx(sweeps.SIM_TIME)
        assert explored[-1] == pytest.approx(final, abs=1e-4)  # the series ends at the final score
    # polars reads the same table, the series as a list of floats
    other = pl.read_parquet(sweeps.small_sweep() / sweep.RESULTS)
    assert other.shape == frame.shape
    assert other.schema["explored_over_time"] == pl.List(pl.Float64)


def test_a_sweep_run_again_skips_its_done_runs_and_one_deleted_row_is_run_again() -> None:
    out = sweeps.small_sweep()
    before = (out / sweep.RESULTS).read_bytes()
    code, result = sweeps.run_sweep_cli(out, "--workers", "2")
    assert code == 0 and (result["ran"], result["skipped"]) == (0, 8)
    assert (out / sweep.RESULTS).read_bytes() == before  # nothing to run: the table is untouched
    frame = table(out)
    dropped = frame.iloc[5]
    rows = [row for row in sweep.read_rows(out / sweep.RESULTS) if row["run_key"] != dropped.run_key]
    sweep.write_rows(out / sweep.RESULTS, rows)
    code, result = sweeps.run_sweep_cli(out, "--workers", "2")
    assert code == 0 and (result["ran"], result["skipped"]) == (1, 7)
    again = table(out)
    assert len(again) == 8 and again.iloc[5].run_key == dropped.run_key  # back in its place
    assert deterministic(again).equals(deterministic(frame))


def test_one_spec_gives_the_same_rows_with_one_worker_as_with_two(tmp_path: Path) -> None:
    two = table(sweeps.small_sweep())
    code, result = sweeps.run_sweep_cli(tmp_path / "one", "--workers", "1")
    assert code == 0 and result["ran"] == 8
    one = table(tmp_path / "one")
    assert list(one.columns) == list(two.columns)
    assert deterministic(one).equals(deterministic(two))
    assert not one.worker.equals(two.worker) or not one.finished_at.equals(two.finished_at)  # timing differs


def test_a_failing_run_is_recorded_in_its_row_and_the_others_complete(tmp_path: Path) -> None:
    sweeps.local_ray()
    argv = ["sweep", "--scenarios", "stripes", "--seeds", "1", "--sensors", "stereo,ideal"]
    argv += ["--set", "near_hold=-1,0", "--max-sim-time", "2", "--quiet", "--out", str(tmp_path)]
    assert main(argv) == EXIT_NOT_COMPLETED  # a sweep with a failed run is not complete
    frame = table(tmp_path)
    assert len(frame) == 4
    failed = frame[frame["param.near_hold"] == -1.0]
    done = frame[frame["param.near_hold"] == 0.0]
    assert len(failed) == 2 and len(done) == 2
    assert failed.error.str.contains("near_hold must be a finite number of seconds >= 0").all()
    assert failed.map_accuracy.isna().all() and failed.status.isna().all()
    assert done.error.isna().all() and done.map_accuracy.notna().all()
    assert (failed.error.str.len() <= sweep.ERROR_LIMIT).all()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--scenarios", "lab", "--seeds", "0"], "--seeds: a count of seeds must be at least 1"),
        (["--scenarios", "lab", "--seeds", "3-1"], "--seeds: '3-1' is not a range"),
        (["--scenarios", "lab", "--seeds", "1,x"], "--seeds: expected whole numbers"),
        (["--scenarios", "lab", "--sensors", "stereo,sonarx"], "--sensors: unknown sensor 'sonarx'"),
        (["--scenarios", "lab", "--set", "nonsense=1"], "--set nonsense: nonsense: AgentConfig has no"),
        (
            ["--scenarios", "lab", "--set", "grid.update=bogus"],
            "--set grid.update: grid.update: must be one of",
        ),
        (
            ["--scenarios", "lab", "--set", "near_offset=abc"],
            "--set near_offset: near_offset: must be a number",
        ),
        (["--scenarios", "lab", "--set", "grid.step=0"], "--set grid.step: grid.step:"),
        (["--scenarios", "lab", "--set", "near_offset"], "--set: expected PARAM=V1,V2"),
        (["--scenarios", "nowhere"], "--scenarios: nowhere: no such scenario"),
        (["--scenarios", "lab", "--max-sim-time", "-1"], "--max-sim-time: must be a positive number"),
        (["--scenarios", "lab", "--workers", "0"], "--workers: must be at least 1"),
        (["--scenarios", "lab", "--goal", "99,99"], "--goal: (99, 99) is outside lab"),
        (["--scenarios", "lab", "--task", "goal"], "--goal: a goal task needs a goal"),
        (["--seeds", "2"], "--scenarios: give the scenarios"),
        (["--scenarios", "lab", "--serial", "--address", "auto"], "--serial runs without Ray"),
    ],
)
def test_bad_input_is_refused_in_one_line_naming_the_flag_and_writes_nothing(
    flags: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["sweep", *flags, "--out", str(out), "--quiet"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert message in err, err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_spec_file_is_read_and_its_keys_checked_and_flags_override_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "sweep.yaml"
    spec.write_text(
        "scenarios: [lab, stripes]\nseeds: 1-3\nsensors: [ideal]\nset:\n  grid.update: [paper, guarded]\n"
    )
    resolved = sweep.resolve(sweep.SweepInput(file=sweep.read_spec_file(spec), seeds="2,5"))
    assert resolved.seeds == (2, 5) and resolved.sensors == ("ideal",)
    runs = resolved.runs()
    assert len(runs) == 2 * 2 * 1 * 2
    assert [dict(r.params)["grid.update"] for r in runs[:2]] == ["paper", "guarded"]
    bad = tmp_path / "bad.json"
    bad.write_text('{"scenarios": ["lab"], "worlds": 3}')
    assert main(["sweep", str(bad), "--out", str(tmp_path / "x"), "--quiet"]) == EXIT_BAD_INPUT
    assert "unknown key 'worlds'" in capsys.readouterr().err


def test_without_ray_the_sweep_says_how_to_install_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    argv = ["sweep", "--scenarios", "lab", "--max-sim-time", "1", "--quiet", "--out", str(tmp_path)]
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert "pip install -e '.[sweep]'" in err and len(err.splitlines()) == 1
    assert not (tmp_path / sweep.RESULTS).exists()


def test_the_run_key_is_the_spec_and_nothing_else() -> None:
    a = RunSpec("lab", seed=1, params=(("grid.update", "guarded"), ("near_offset", 0.25)))
    b = RunSpec("lab", seed=1, params=(("near_offset", 0.25), ("grid.update", "guarded")))
    assert a.key == b.key and len(a.key) == 16  # the parameters' order does not matter
    changed = [
        RunSpec("lab", seed=2, params=a.params),
        RunSpec("lab", seed=1, sensor="ideal", params=a.params),
        RunSpec("lab", seed=1, params=a.params, max_sim_time=60.0),
        RunSpec("lab", seed=1, params=(("grid.update", "paper"), ("near_offset", 0.25))),
        RunSpec("stripes", seed=1, params=a.params),
    ]
    assert len({a.key, *(c.key for c in changed)}) == 6
    with pytest.raises(ValueError, match="sensor"):
        RunSpec("lab", sensor="radar")
    with pytest.raises(ValueError, match="goal"):
        RunSpec("lab", task="goal")


def test_parameters_are_parsed_by_their_fields_type_and_checked_by_the_config() -> None:
    assert parse_param("grid.update", "guarded") == "guarded"
    assert parse_param("near_offset", "0.25") == 0.25
    assert parse_param("grid.miss_step", "12") == 12
    assert parse_param("grid.floor_clears", "false") is False
    assert parse_param("stereo.uniqueness_ratio", "none") is None
    assert parse_param("tracker", "none") is None
    config = apply_params(AgentConfig(), [("grid.update", "guarded"), ("looking.reach", "1.5")])
    assert config.grid.update == "guarded" and config.grid.floor_clears is True  # the rest kept
    assert config.looking is not None and config.looking.reach == 1.5  # an optional stage turned on
    for name, value, message in [
        ("grid.nope", "1", "GridConfig has no parameter 'nope'"),
        ("grid.miss_step", "1.5", "must be a whole number"),
        ("grid.update", "fast", "must be one of paper, guarded"),
        ("near_offset.x", "1", "has no parameters inside it"),
        ("grid", "3", "grid is a group of parameters"),
    ]:
        with pytest.raises(ParamError, match=message):
            parse_param(name, value)


def test_a_run_episode_gives_the_summary_its_series_and_its_provenance() -> None:
    spec = RunSpec("stripes", seed=3, sensor="ideal", max_sim_time=6.0)
    result = experiment.run_episode(spec)
    again = experiment.run_episode(spec)
    assert experiment.strip_timing(result) == experiment.strip_timing(again)  # bit for bit
    assert result["spec"] == spec.as_dict() and result["run_key"] == spec.key
    assert result["code_version"] == experiment.code_version()
    series = result["explored_over_time"]
    assert series["t"] == [0.0, 5.0, 6.0] and len(series["explored"]) == 3
    assert series["explored"][-1] == pytest.approx(result["explored_fraction"], abs=1e-4)
    assert result["completion_time"] is None and result["completion_distance"] is None  # not done in 6 s
    assert result["status"] == "moving" and math.isclose(result["sim_time"], 6.0)


def test_a_long_run_keeps_a_bounded_evenly_spread_set_of_grids(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(experiment, "MAX_SNAPSHOTS", 4)
    # the sensor that renders nothing it needs (the reference range sensor) keeps the run short
    spec = experiment.RunSpec("calibration", sensor="ideal", max_sim_time=40.0)
    episode = experiment.Episode(spec, keep_snapshots=True)
    result = episode.run()
    assert result["status"] == "moving"  # stopped by the limit, on a sample time, not by its end
    times = [snap.time for snap in episode.snapshots]
    samples = len(episode.series_t)
    assert samples >= 9  # 40 s at one sample per 5 s: the set was thinned at least twice
    assert 2 <= len(times) <= 4 and times[0] == episode.series_t[0]
    steps = [b - a for a, b in itertools.pairwise(times)]
    assert (
        all(math.isclose(step, steps[0]) for step in steps) and steps[0] >= 4 * experiment.SERIES_EVERY - 1e-9
    )
