"""The first start: the install step compiles the numba kernels (``python -m server.warmup``) so that
the service compiles nothing when it starts; ``spinoza serve`` says so when it will compile, before
its port answers; pip's setuptools banners are silenced."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import httpx
from conftest import free_port

from server import warmup
from server.app import start_message
from server.runner import IMAGE_NAMES, Explore, Runner, SetGoal

ROOT = Path(__file__).resolve().parents[1]
SPINOZA = Path(sys.executable).parent / "spinoza"
SERVE_TIMEOUT = 600.0  # s: a start that compiles on a fresh clone
FRAMES = 3  # stereo frames the service runs after the warm-up


def test_after_the_warm_up_the_service_compiles_nothing() -> None:
    from numba.core import event

    warmup.warm_up()
    assert warmup.uncached_kernels() == []  # and it is on disk, for the next process
    before = {name: len(kernel.overloads) for name, kernel in warmup.kernels().items()}
    with event.install_recorder("numba:compile") as compiled:
        runner = Runner("lab", speed=50)
        runner.start()
        try:
            runner.submit(Explore()).result(timeout=60)
            deadline = time.monotonic() + 120
            while runner.snapshot()["frames"] < FRAMES and time.monotonic() < deadline:
                time.sleep(0.05)
            runner.submit(SetGoal(2.2, 2.0)).result(timeout=60)
            for name in IMAGE_NAMES:
                runner.image_png(name)
        finally:
            runner.close()
    after = {name: len(kernel.overloads) for name, kernel in warmup.kernels().items()}
    assert compiled.buffer == [], [e.data["dispatcher"] for _, e in compiled.buffer]
    assert after == before


def test_without_a_cache_every_kernel_is_to_compile_and_serve_says_so(tmp_path: Path) -> None:
    code = (
        "from server.app import start_message; from server.warmup import uncached_kernels; "
        "todo = uncached_kernels(); print(len(todo)); print(start_message('lab', len(todo)))"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    count, message = out.stdout.splitlines()
    assert int(count) == len(warmup.kernels()) > 0
    assert f"compiling {count} numba kernels, first start only" in message


def test_the_start_message_names_no_compilation_when_all_is_cached() -> None:
    assert "compiling" not in start_message("lab", 0)


def port_answers(port: int) -> bool:
    """The service answers HTTP on the port (``serve`` binds the port before it starts, so that a taken
    one fails at once: a TCP connect alone succeeds from the start and waits in the backlog)."""
    try:
        return httpx.get(f"http://127.0.0.1:{port}/api/state", timeout=0.5).status_code == 200
    except httpx.HTTPError:
        return False


def test_serve_says_it_is_starting_before_its_port_answers() -> None:
    port = free_port()
    command = [str(SPINOZA), "serve", "--port", str(port), "--no-viser", "--scenario", "lab"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert process.stdout is not None
        first = process.stdout.readline()
        answered_at_first_line = port_answers(port)
        ready = process.stdout.readline()
        deadline = time.monotonic() + SERVE_TIMEOUT
        while not port_answers(port) and time.monotonic() < deadline:
            time.sleep(0.2)
        state = httpx.get(f"http://127.0.0.1:{port}/api/state", timeout=10)
    finally:
        process.terminate()
        process.wait(timeout=30)
    assert first.startswith("Starting Spinoza on lab"), first
    assert not answered_at_first_line
    assert ready.startswith(f"Spinoza on http://127.0.0.1:{port}/"), ready
    assert state.status_code == 200


def test_the_install_step_warms_the_cache_after_pip_and_silences_setuptools() -> None:
    lines = (ROOT / "Makefile").read_text().splitlines()
    recipe = lines[lines.index("$(STAMP): $(BIN)/python pyproject.toml") + 1 :]
    recipe = recipe[: next(i for i, line in enumerate(recipe) if not line.startswith("\t"))]
    install = next(i for i, line in enumerate(recipe) if "pip install --quiet -e" in line)
    assert "$(QUIET_PIP)" in recipe[install]
    assert recipe[install + 1].strip() == "$(BIN)/python -m server.warmup"
    assert recipe[-1].strip() == "touch $(STAMP)"
    # the licence as an SPDX string: setuptools' deprecation banner for a licence table is gone
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert project["project"]["license"] == "MIT"
    assert project["build-system"]["requires"] == ["setuptools>=77"]
