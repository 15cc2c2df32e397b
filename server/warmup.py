"""Compile the numba kernels once, so that the first ``spinoza serve`` starts in seconds:
``python -m server.warmup`` (the Makefile's install step runs it after pip).

numba compiles a kernel at its first call and caches the result on disk (``cache=True``: in
``__pycache__`` beside the kernel's module, or under ``NUMBA_CACHE_DIR``), keyed by the kernel's
source file; later processes load it in milliseconds. On a fresh clone nothing is cached, and the
first start of the service compiled every kernel while its port stayed closed (about two minutes on
2 cores). The warm-up runs what the service runs: the closed loop on ``lab`` exploring for a few
stereo frames (render, stereo, planar map, grid update, distance transform, the search for the
nearest unknown cell), then planning to a goal. ``tests/test_warmup.py`` checks that the service's
start and its first commands compile nothing after it.

:func:`uncached_kernels` tells, without compiling, which kernels have no valid cache: ``spinoza
serve`` uses it to say that a start will compile them.
"""

from __future__ import annotations

import sys
import time
from typing import Any

WARMUP_SCENARIO = "lab"
WARMUP_FRAMES = 3  # stereo frames explored
WARMUP_GOAL = (2.2, 2.0)  # m: free floor ahead of lab's start
WARMUP_GOAL_STEPS = 10  # control steps towards it


def kernels() -> dict[str, Any]:
    """The numba kernels of the imported ``spinoza`` modules that are compiled on their own (the
    ``inline="always"`` helpers are compiled into their callers), by ``module.name``."""
    from numba.core.registry import CPUDispatcher

    found: dict[str, Any] = {}
    for module_name, module in sorted(sys.modules.items()):
        if module is None or not (module_name == "spinoza" or module_name.startswith("spinoza.")):
            continue
        for name, value in vars(module).items():
            if (
                isinstance(value, CPUDispatcher)
                and value.__module__ == module_name
                and value.targetoptions.get("inline") != "always"
            ):
                found[f"{module_name}.{name}"] = value
    return found


def _has_valid_cache(kernel: Any) -> bool:
    """True when the kernel's disk cache holds an entry for its current source (numba checks the
    source file's time stamp and size); False when it holds none, or when the cache cannot be read."""
    try:
        return bool(kernel._cache._cache_file._load_index())
    except Exception:  # numba's cache layout is not public: when it changes, assume a compile
        return False


def uncached_kernels() -> list[str]:
    """The kernels (of :func:`kernels`) that the next call will compile rather than load; imports the
    loop's modules first, so that all their kernels are seen."""
    import spinoza.simulation  # noqa: F401  (imports every stage with kernels)

    return [name for name, kernel in kernels().items() if not _has_valid_cache(kernel)]


def warm_up() -> list[str]:
    """Call every kernel the service uses once (compiling it, or loading it from the cache); returns
    the names of the kernels compiled or loaded."""
    from spinoza.agent import Mode
    from spinoza.sim.scenario import load_scenario
    from spinoza.simulation import Simulation

    sim = Simulation.with_agent()
    sim.reset(load_scenario(WARMUP_SCENARIO), None)
    agent = sim.agent
    assert agent is not None
    agent.start_exploring()
    while agent.frames < WARMUP_FRAMES and agent.mode == Mode.EXPLORE:
        sim.step()
    sim.set_goal(*WARMUP_GOAL)
    for _ in range(WARMUP_GOAL_STEPS):
        sim.step()
    return [name for name, kernel in kernels().items() if kernel.overloads]


def main() -> int:
    todo = uncached_kernels()
    if todo:
        print(
            f"compiling {len(todo)} numba kernels once (a few minutes on 2 cores; cached afterwards)...",
            file=sys.stderr,
            flush=True,
        )
    start = time.perf_counter()
    ready = warm_up()
    print(f"numba kernels ready: {len(ready)} in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
