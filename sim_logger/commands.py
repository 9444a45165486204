"""CLI subcommands of this part (registered by affordlake.cli; no heavy imports here)."""

from __future__ import annotations

import argparse
from pathlib import Path

from affordlake.cli_args import add_lake, add_summary, print_summary
from affordlake.schemas.action_frame import ACTION_FRAMES, DEFAULT_ACTION_FRAME
from affordlake.schemas.tool_orientation import DEFAULT_TOOL_ORIENTATION, TOOL_ORIENTATIONS
from affordlake.sim_logger.choices import EXECUTORS, RENDERERS


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this part's subcommands."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate affordance episodes into a lake (MCAP + MP4 per episode)",
        description="Simulate random push actions on the YCB objects with PyBullet; "
        "one MCAP log (and one MP4) per episode. Rerunning resumes.",
    )
    add_lake(p, create=True)
    p.add_argument(
        "--objects",
        default="all",
        help="'all' or comma-separated YCB ids (e.g. 025_mug,055_baseball)",
    )
    p.add_argument(
        "--episodes-per-object", type=int, default=2, metavar="N", help="episodes of each object"
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="S",
        help="batch seed: episode (S, object, index) is the same bytes on every run",
    )
    p.add_argument(
        "--workers", type=int, default=None, metavar="K", help="worker processes (--executor local)"
    )
    p.add_argument(
        "--video",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="render the camera (MCAP video + MP4); --no-video for physics only",
    )
    p.add_argument(
        "--ycb-dir",
        type=Path,
        default=None,
        help="real YCB meshes: a folder of YCB object folders (a YCB download), one object"
        " folder, or its google_16k folder; objects outside the 9 join the catalog"
        " (masses from sim_logger/ycb_objects.csv)",
    )
    p.add_argument(
        "--distractors",
        type=int,
        default=0,
        metavar="K",
        help="K other catalog objects (chosen by the seed) placed around the target, drawn"
        " blue; effects stay the target's (default 0: one object, as the paper)",
    )
    p.add_argument(
        "--renderer",
        choices=RENDERERS,
        default="tiny",
        help="TinyRenderer (CPU) or PyBullet's eglRenderer plugin (GPU EGL, or Mesa llvmpipe)",
    )
    p.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local: this machine's processes; ray: tasks on a Ray cluster (the ray extra)",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        metavar="auto|HOST:PORT",
        help="the Ray cluster to join (default: start a local Ray on this machine)",
    )
    p.add_argument(
        "--direct",
        action="store_true",
        help="Ray workers write into the lake themselves (the lake must be on a filesystem"
        " every node shares); default: they send the files back and this process writes them",
    )
    p.add_argument(
        "--max-in-flight",
        type=int,
        default=None,
        metavar="N",
        help="Ray tasks submitted at once (default: 2 per cluster CPU)",
    )
    p.add_argument(
        "--action-frame",
        choices=ACTION_FRAMES,
        default=DEFAULT_ACTION_FRAME,
        help="where actions are measured from: support (the object's x, y on the table, z = 0"
        " at the table; default) or centroid (the object's centroid, before schema 3)",
    )
    p.add_argument(
        "--tool-orientation",
        choices=TOOL_ORIENTATIONS,
        default=DEFAULT_TOOL_ORIENTATION,
        help="where the open gripper points in a line, poke or sweep: forward (default:"
        " parallel to the table along the action's +x, the paper's 'parallel to the ground"
        " plane'; table clearance 4.5 cm) or down (every episode before 0.3.0)",
    )
    p.add_argument(
        "--actions",
        default="line",
        metavar="TYPES",
        help="comma-separated action primitives, from line,poke,sweep,grasp; episode i of"
        " each object runs the (i mod n)-th (default: line, the paper's 4 s straight line)",
    )
    p.add_argument(
        "--line-duration",
        default=None,
        metavar="S|MIN:MAX",
        help="a line's duration in seconds, fixed or uniform in MIN:MAX (default: 4, the paper's)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_summary(p)
    p.set_defaults(func=run)


def make_executor(args: argparse.Namespace):
    """The executor the options ask for, or a one-line error for options that do not fit."""
    from affordlake.errors import AffordlakeError

    if args.executor != "ray":
        given = [
            flag
            for flag, value in (
                ("--ray-address", args.ray_address),
                ("--direct", args.direct),
                ("--max-in-flight", args.max_in_flight),
            )
            if value
        ]
        if given:
            raise AffordlakeError(f"{', '.join(given)}: only with --executor ray")
        return None
    if args.workers is not None:
        raise AffordlakeError(
            "--workers is for --executor local: a Ray cluster runs one episode per CPU"
        )
    from affordlake.sim_logger.ray_connect import import_ray, probe_address

    import_ray()  # before any work: a missing extra or a dead address is one line, at once
    if args.ray_address and args.ray_address != "auto":
        probe_address(args.ray_address.removeprefix("ray://"))
    from affordlake.sim_logger.ray_executor import RayExecutor

    return RayExecutor(
        address=args.ray_address, direct=args.direct, max_in_flight=args.max_in_flight
    )


def parse_objects(text: str) -> list[str] | None:
    if text.strip() in ("", "all"):
        return None
    return [o.strip() for o in text.split(",") if o.strip()]


def parse_line_duration(text: str | None) -> tuple[float | None, tuple[float, float] | None]:
    """``--line-duration``: (fixed seconds or None, (low, high) range or None)."""
    from affordlake.errors import AffordlakeError

    if text is None:
        return None, None
    try:
        values = [float(v) for v in text.split(":")]
    except ValueError:
        values = []
    if len(values) not in (1, 2) or min(values, default=0.0) <= 0 or values != sorted(values):
        raise AffordlakeError(
            f"--line-duration {text!r}: give seconds > 0, S or MIN:MAX (e.g. 4 or 1:4)"
        )
    if len(values) == 1:
        return values[0], None
    return None, (values[0], values[1])


def sim_params(args: argparse.Namespace):
    """The SimParams the options ask for (frame, primitives, the line's duration)."""
    from dataclasses import replace

    from affordlake.schemas.action_types import parse_action_types
    from affordlake.sim_logger.episode import SimParams

    params = SimParams(
        action_frame=args.action_frame,
        action_types=parse_action_types(args.actions),
        distractors=args.distractors,
    ).for_tool(args.tool_orientation)
    fixed, span = parse_line_duration(args.line_duration)
    if fixed is not None:
        params = replace(params, duration_s=fixed)
    if span is not None:
        params = replace(params, primitives=replace(params.primitives, line_duration_s=span))
    return params


def run(args: argparse.Namespace) -> int:
    from affordlake.lake import Lake
    from affordlake.sim_logger.batch import simulate

    params = sim_params(args)
    executor = make_executor(args)
    result = simulate(
        args.lake,
        objects=parse_objects(args.objects),
        episodes_per_object=args.episodes_per_object,
        seed=args.seed,
        workers=args.workers or 1,
        video=args.video,
        ycb_dir=args.ycb_dir,
        renderer=args.renderer,
        progress=not (args.no_progress or args.quiet),
        params=params,
        executor=executor,
    )
    lake = Lake.of(args.lake)
    lines = [
        f"{len(result.finished)} episodes simulated, {len(result.skipped)} already done, "
        f"{len(result.failed)} failed"
    ]
    lines += [f"  failed {eid}: {reason}" for eid, reason in result.failed]
    lines.append(f"episodes: {lake.episodes_dir}")
    if args.video:
        lines.append(f"videos:   {lake.videos_dir}")
    done = result.finished or result.skipped
    if done:
        oid = done[0].rsplit("-s", 1)[0]
        lines.append(f"open one in Rerun: rerun {lake.episode_mcap(oid, done[0])}")
    summary = {
        "finished": result.finished,
        "skipped": result.skipped,
        "failed": [{"episode_id": e, "reason": r} for e, r in result.failed],
        "action_frame": args.action_frame,
        "tool_orientation": args.tool_orientation,
        "distractors": args.distractors,
        "actions": list(params.action_types),
        "lake": str(lake.root),
    }
    print_summary(args, "\n".join(lines), summary)
    return 1 if result.failed else 0
