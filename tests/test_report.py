"""``spinoza report``: the page from the small sweep's table and from a run's directory holds its
figures, its headline numbers are the table's (worked out here on their own), it is self-contained,
and bad input is refused; the run's figure data that ``spinoza run --out`` writes."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import sweeps
from scipy import stats

from spinoza import report, sweep
from spinoza.cli import EXIT_BAD_INPUT, EXIT_OK, main

SWEEP_FIGURES = 4  # the comparison, the weak spots, the explored fraction over time, trinocular - binocular
RUN_FIGURES = 10  # the paper's Figures 3 to 12


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> str:
    out = tmp_path_factory.mktemp("report") / "report.html"
    assert (
        main(["report", str(sweeps.small_sweep()), "--run", str(sweeps.small_run()), "--out", str(out)]) == 0
    )
    return out.read_text(encoding="utf-8")


def cells(page: str, table_id: str) -> list[list[str]]:
    """The text of each row's cells of the first table after the heading with ``table_id``."""
    section = page[page.index(f'id="{table_id}"') :]
    body = section[section.index("<tbody>") : section.index("</tbody>")]
    return [re.findall(r"<td>(.*?)</td>", row) for row in re.findall(r"<tr>(.*?)</tr>", body)]


def mean_and_half(values: pd.Series) -> tuple[float, float]:
    v = values.dropna().astype(float).to_numpy()
    half = stats.t.ppf(0.975, len(v) - 1) * np.std(v, ddof=1) / math.sqrt(len(v))
    return float(np.mean(v)), float(half)


def test_the_page_holds_the_sweep_s_and_the_run_s_figures(page: str) -> None:
    images = re.findall(r"<img [^>]*>", page)
    assert len(images) == SWEEP_FIGURES + RUN_FIGURES
    for n in range(3, 13):
        assert f'id="fig{n}"' in page, f"Figure {n} missing"
    for section in ("findings", "headline", "per-world", "trinocular"):
        assert f'id="{section}"' in page
    # the ideal rig's raw and corrected images are the same, and the caption says so
    assert "the raw and the corrected image are the same" in page


def test_the_page_is_self_contained(page: str) -> None:
    assert "http://" not in page and "https://" not in page
    sources = re.findall(r'src="([^"]*)"', page)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources)
    assert "<link" not in page and "<script" not in page and "url(" not in page


def test_the_headline_numbers_are_the_table_s(page: str) -> None:
    frame = pd.read_parquet(sweeps.small_sweep() / sweep.RESULTS)
    rows = {row[0]: row for row in cells(page, "headline")}
    assert set(rows) == set(sweeps.SENSORS)
    for sensor in sweeps.SENSORS:
        runs = frame[frame.sensor == sensor]
        row = rows[sensor]
        assert row[1] == f"{len(runs)} (0)"
        mean, half = mean_and_half(runs.map_accuracy)
        assert row[2] == f"{mean:.3f} ± {half:.3f}"
        mean, half = mean_and_half(runs.false_free_cells)
        assert row[3] == f"{mean:.1f} ± {half:.1f}"
        mean, half = mean_and_half(runs.thin_obstacles_blocked)  # clutter's runs only: stripes has none
        assert row[8] == f"{mean:.3f} ± {half:.3f}"
        assert row[5] == "n/a"  # no run of 12 s finishes exploring


def test_the_text_states_what_the_table_says(page: str) -> None:
    frame = pd.read_parquet(sweeps.small_sweep() / sweep.RESULTS)
    findings = re.findall(r"<li>(.*?)</li>", page[page.index('id="findings"') :])
    text = " ".join(findings)
    assert text.startswith("8 runs: 2 worlds (clutter, stripes) x 2 seeds x 2 variants")
    best = frame.groupby("sensor").map_accuracy.mean().idxmax()
    assert f"{best} maps most accurately" in text.replace(best.capitalize(), best)
    for world in sweeps.WORLDS:  # trinocular against binocular on every world, with the paired means
        tri = frame[(frame.scenario == world) & (frame.sensor == "stereo")].map_accuracy.mean()
        bi = frame[(frame.scenario == world) & (frame.sensor == "binocular")].map_accuracy.mean()
        q = "&#x27;"  # the page escapes the apostrophe
        said = f"On {world}, trinocular stereo{q}s map accuracy is {tri:.3f} against binocular{q}s {bi:.3f}"
        assert said in text
    assert "No run finished within its 12 s" in text
    assert "Thin obstacles (solids under 0.1 m across) stand in clutter" in text
    # the weak spots: per hard thing, the sensor whose maps hold least of it, with its mean
    thin = frame.groupby("sensor").thin_obstacles_blocked.mean()
    if thin.min() < thin.max():
        said = "Thin obstacles blocked (share of solids &lt; 0.1 m, over the worlds that have them): "
        assert f"{said}{thin.idxmin()} holds least, {thin.min():.3f}" in text
    textured = frame.groupby("sensor").textured_faces_blocked.mean()
    assert textured.notna().all()  # every world has textured faces
    if textured.min() < textured.max():
        assert f"{textured.idxmin()} holds least, {textured.min():.3f}" in text
    blank = frame.groupby("sensor").blank_faces_blocked.mean()
    if blank.round(3).nunique() == 1:  # a tie names no variant as holding least
        assert f"Blank faces held (share of face cells blocked, over the worlds that have them): every " \
            f"variant holds the same, {blank.iloc[0]:.3f}" in text  # fmt: skip
    assert 'id="weak-spots"' in page


def test_a_run_writes_the_figure_data_the_report_reads() -> None:
    run = sweeps.small_run()
    meta = json.loads((run / report.FIGURE_META).read_text())
    assert meta["scenario"] == "lab" and meta["raw_rig"] is False and meta["sim_time"] == sweeps.RUN_TIME
    with np.load(run / report.FIGURE_DATA) as data:
        # the map grows with what is seen: the last grid holds the world's 240 x 200 cells, about
        assert data["grid"].shape == data["clearance"].shape
        assert data["grid"].shape[0] >= 200 and data["grid"].shape[1] >= 240
        assert data["raw_ref"].shape == data["rectified_ref"].shape == data["disparity"].shape
        np.testing.assert_array_equal(data["raw_ref"], data["rectified_ref"])  # the ideal rig
        times = data["progress_times"]
        assert (
            len(times) == 2
            and abs(times[0] - sweeps.RUN_TIME / 3) <= 5
            and abs(times[1] - 2 * sweeps.RUN_TIME / 3) <= 5
        )
        assert len(data["planar_range"]) == 128 and data["trajectory"].shape[1] == 10
    planar = (run / report.PLANAR_CSV).read_text().splitlines()
    assert planar[0] == "column,bearing_rad,range_m,range_near_m,range_far_m,valid" and len(planar) == 129
    for name in ("progress_1.png", "progress_2.png", "map.png", "ref.png"):
        assert (run / name).is_file()


def test_a_report_of_a_run_alone_and_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run.html"
    assert main(["report", "--run", str(sweeps.small_run()), "--out", str(out)]) == EXIT_OK
    assert out.read_text().count("<img ") == RUN_FIGURES
    capsys.readouterr()
    for argv, message in [
        (["report", str(tmp_path), "--out", str(tmp_path / "r.html")], "DIR: no results.parquet"),
        (["report", "--run", str(tmp_path), "--out", str(tmp_path / "r.html")], "--run:"),
        (
            ["report", str(sweeps.small_sweep()), "--out", str(tmp_path / "r.pdf")],
            "--out: the report must end in .html",
        ),
        (["report", "--out", str(tmp_path / "r.html")], "DIR: give a sweep's directory"),
    ]:
        assert main(argv) == EXIT_BAD_INPUT
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "r.html").exists()


def test_an_interval_is_student_t_and_none_from_one_value() -> None:
    values = [0.9, 0.95, 0.97, 0.99]
    got = report.interval([*values, None, float("nan")])
    assert got.n == 4 and got.mean == pytest.approx(np.mean(values))
    assert got.half == pytest.approx(stats.t.ppf(0.975, 3) * np.std(values, ddof=1) / 2)
    assert report.interval([0.5]).text(2) == "0.50 (1 run)"
    assert report.interval([]).text(2) == "n/a"
