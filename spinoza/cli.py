"""The ``spinoza`` command line (DESIGN 5).

Exit codes: 0 success, 1 bad input (a one-line reason on stderr), 3 task not completed.
Subcommands so far: ``render`` (what the robot's cameras see, with the truth beside it) and
``bench`` (timings as ratios against a peer in the same process).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from spinoza import bench, imageio
from spinoza.render import CAMERA_NAMES, Renderer, RigConfig, make_rig
from spinoza.scenario import Scenario, ScenarioError, load_scenario, parse_scenario
from spinoza.world import World

EXIT_OK, EXIT_BAD_INPUT, EXIT_NOT_COMPLETED = 0, 1, 3


class CliError(ValueError):
    """Bad command-line input; the message is printed as the one-line reason."""


def _floats(text: str, count: int, what: str) -> tuple[float, ...]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise CliError(f"{what}: expected {count} comma-separated numbers, got {text!r}") from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise CliError(f"{what}: expected {count} finite comma-separated numbers, got {text!r}")
    return values


def _load(args: argparse.Namespace) -> Scenario:
    resolution = getattr(args, "resolution", None)
    if resolution is not None and not (math.isfinite(resolution) and resolution > 0):
        raise CliError(f"--resolution: must be a positive number of metres, got {resolution}")
    return load_scenario(args.scenario, resolution=resolution)


def _with_pose(scenario: Scenario, pose: tuple[float, ...]) -> Scenario:
    """The scenario with the robot placed at ``pose``, validated like a scenario file's start."""
    data = scenario.model_dump(mode="json")
    data["robot"]["start"] = list(pose)
    try:
        return parse_scenario(data, "--pose")
    except ScenarioError as error:
        raise CliError(str(error).splitlines()[0]) from None


def cmd_render(args: argparse.Namespace) -> int:
    scenario = _load(args)
    if args.pose is not None:
        scenario = _with_pose(scenario, _floats(args.pose, 3, "--pose"))
    seed = scenario.seed if args.seed is None else args.seed
    world = World(scenario)
    renderer = Renderer(make_rig(RigConfig.from_spec(scenario.rig)))
    frame = renderer.render(world.snapshot(), np.random.default_rng(seed))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CliError(f"--out: cannot create {out}: {error.strerror}") from None
    written: list[Path] = []
    for name in CAMERA_NAMES:
        imageio.write_png(out / f"{name}.png", frame.images[name])
        imageio.write_pfm(out / f"depth_{name}.pfm", frame.depth[name])
        written += [out / f"{name}.png", out / f"depth_{name}.pfm"]
    imageio.write_png(out / "depth_ref.png", imageio.depth_to_grey(frame.depth["ref"]))
    imageio.write_pfm(out / "disparity_true.pfm", frame.disparity)
    imageio.write_png(out / "disparity_true.png", imageio.disparity_to_png16(frame.disparity))
    written += [out / "depth_ref.png", out / "disparity_true.pfm", out / "disparity_true.png"]
    pose = frame.T_world_robot
    print(
        f"rendered {scenario.name} from pose ({pose.x:.2f}, {pose.y:.2f}, {pose.theta:.2f}) into {out}/: "
        + ", ".join(p.name for p in written)
    )
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    if args.frames < 1:
        raise CliError(f"--frames: must be at least 1, got {args.frames}")
    results = bench.run(args.target, frames=args.frames)
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(bench.format_results(results))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="spinoza", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    render = sub.add_parser("render", help="render what the three cameras see, with true depth and disparity")
    render.add_argument("--scenario", required=True, help="a shipped name, a .json file, or a map file")
    render.add_argument("--pose", help="X,Y,THETA in metres and radians (default: the scenario's start)")
    render.add_argument("--resolution", type=float, help="metres per pixel or cell of a map file")
    render.add_argument("--seed", type=int, help="camera-noise seed (default: the scenario's)")
    render.add_argument("--out", required=True, help="directory for the PNG and PFM files")
    render.set_defaults(func=cmd_render)

    bench_parser = sub.add_parser("bench", help="benchmarks, as ratios against a peer in the same process")
    bench_parser.add_argument("target", nargs="?", default="all", choices=[*bench.TARGETS, "all"])
    bench_parser.add_argument("--frames", type=int, default=30, help="frames to time (median reported)")
    bench_parser.add_argument("--json", action="store_true", help="print the results as JSON")
    bench_parser.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (CliError, ScenarioError, imageio.ImageFileError) as error:
        print(f"spinoza {args.command}: {error}".splitlines()[0], file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
