"""One small sweep and one short run shared by the sweep, report and report-browser tests.

Made once per test process (cached), so that the modules that need them pay once: a local Ray of 2
CPUs (started as ``spinoza sweep`` starts it, and stopped when the process exits), the sweep
``clutter`` and ``stripes`` x seeds 1, 2 x ``stereo`` and ``binocular`` with runs of
:data:`SIM_TIME` s through ``spinoza sweep --workers 2``, and ``spinoza run --out`` on ``lab``.
``clutter`` has thin poles (the thin-obstacle metric has something to count), ``stripes`` is where
trinocular and binocular stereo part, and the two sensors give the report its trinocular against
binocular comparison.
"""

from __future__ import annotations

import atexit
import functools
import json
import shutil
import tempfile
from pathlib import Path

from spinoza import sweep
from spinoza.cli import main

WORLDS = ("clutter", "stripes")
SEEDS = (1, 2)
SENSORS = ("stereo", "binocular")
SIM_TIME = 12.0  # s simulated per run: short, and long enough for the maps to differ
SWEEP_ARGS = [
    "sweep",
    "--scenarios",
    ",".join(WORLDS),
    "--seeds",
    str(len(SEEDS)),
    "--sensors",
    ",".join(SENSORS),
    "--max-sim-time",
    str(SIM_TIME),
    "--quiet",
    "--json",
]
RUN_TIME = 40.0  # s simulated of the run whose figures the report draws


def _temporary(prefix: str) -> Path:
    """A new temporary directory, removed when the process exits."""
    path = Path(tempfile.mkdtemp(prefix=prefix))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


@functools.cache
def local_ray() -> None:
    """A local Ray of 2 CPUs for this process (stopped at exit); sweeps use it as it is."""
    import ray

    if not ray.is_initialized():
        temp_dir = sweep.start_local_ray(2)
        atexit.register(sweep.stop_ray, temp_dir)


def run_sweep_cli(out: Path, *extra: str) -> tuple[int, dict[str, object]]:
    """``spinoza sweep`` of the small sweep into ``out`` with ``extra`` flags: exit code and JSON."""
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main([*SWEEP_ARGS, "--out", str(out), *extra])
    return code, json.loads(buffer.getvalue())


@functools.cache
def small_sweep() -> Path:
    """The small sweep's directory, run on the local Ray with 2 workers."""
    local_ray()
    out = _temporary("spinoza-sweep-test-") / "sweep"
    code, result = run_sweep_cli(out, "--workers", "2")
    assert code == 0, result
    assert result["ran"] == len(WORLDS) * len(SEEDS) * len(SENSORS), result
    return out


@functools.cache
def small_run() -> Path:
    """A run's directory: ``spinoza run --out`` exploring ``lab`` for :data:`RUN_TIME` s."""
    out = _temporary("spinoza-run-test-") / "run"
    code = main(
        [
            "run",
            "--scenario",
            "lab",
            "--explore",
            "--max-sim-time",
            str(RUN_TIME),
            "--quiet",
            "--out",
            str(out),
        ]
    )
    assert code == 3  # lab takes longer than that to explore
    return out
