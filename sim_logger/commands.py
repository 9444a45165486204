"""CLI subcommands of this part (registered by affordlake.cli; no heavy imports here)."""

from __future__ import annotations

import argparse
from pathlib import Path

from affordlake.cli_args import add_lake
from affordlake.sim_logger.choices import RENDERERS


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
    p.add_argument("--episodes-per-object", type=int, default=2, metavar="N")
    p.add_argument("--seed", type=int, default=0, metavar="S")
    p.add_argument("--workers", type=int, default=1, metavar="K", help="worker processes")
    p.add_argument(
        "--video",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="render the camera (MCAP video + MP4); --no-video for physics only",
    )
    p.add_argument(
        "--ycb-dir", type=Path, default=None, help="folder of real YCB meshes, one per id"
    )
    p.add_argument(
        "--renderer",
        choices=RENDERERS,
        default="tiny",
        help="TinyRenderer (CPU) or PyBullet's eglRenderer plugin (GPU EGL, or Mesa llvmpipe)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    register_view(subparsers)


def parse_objects(text: str) -> list[str] | None:
    if text.strip() in ("", "all"):
        return None
    return [o.strip() for o in text.split(",") if o.strip()]


def run(args: argparse.Namespace) -> int:
    from affordlake.lake import Lake
    from affordlake.sim_logger.batch import simulate

    result = simulate(
        args.lake,
        objects=parse_objects(args.objects),
        episodes_per_object=args.episodes_per_object,
        seed=args.seed,
        workers=args.workers,
        video=args.video,
        ycb_dir=args.ycb_dir,
        renderer=args.renderer,
        progress=not args.no_progress,
    )
    lake = Lake(args.lake)
    print(
        f"{len(result.finished)} episodes simulated, {len(result.skipped)} already done, "
        f"{len(result.failed)} failed"
    )
    for eid, reason in result.failed:
        print(f"  failed {eid}: {reason}")
    print(f"episodes: {lake.episodes_dir}")
    if args.video:
        print(f"videos:   {lake.videos_dir}")
    done = result.finished or result.skipped
    if done:
        oid = done[0].rsplit("-s", 1)[0]
        print(f"open one in Rerun: rerun {lake.episode_mcap(oid, done[0])}")
    return 1 if result.failed else 0


def register_view(subparsers: argparse._SubParsersAction) -> None:
    """``affordlake view``: an episode in Rerun with the arm, the object and their labels."""
    p = subparsers.add_parser(
        "view",
        help="open an episode in Rerun: arm and object meshes, contacts, video, labels",
        description="One Rerun recording per episode (by id, or --where): the object's and"
        " the arm's meshes moving as logged, the tool's path, contacts, video, plots and the"
        " labels people gave. Spawns the viewer unless --save or --web.",
    )
    p.add_argument("episode_id", nargs="?", default=None, metavar="EPISODE_ID")
    p.add_argument("--lake", required=True, type=Path, metavar="DIR_OR_RELEASE")
    p.add_argument("--where", default=None, metavar="SQL", help="SQL predicate on episodes")
    p.add_argument("--limit", type=int, default=20, metavar="N", help="at most N episodes")
    p.add_argument("--save", type=Path, default=None, metavar="FILE.rrd", help="save, not show")
    p.add_argument("--web", action="store_true", help="serve the web viewer instead")
    p.add_argument("--model", type=Path, default=None, metavar="DIR", help="trained model")
    p.add_argument("--ycb-dir", type=Path, default=None, help="the real YCB scans simulated")
    p.set_defaults(func=run_view)


def run_view(args: argparse.Namespace) -> int:
    from affordlake.errors import AffordlakeError
    from affordlake.sim_logger.rerun_view import view

    if not args.lake.is_dir():
        raise AffordlakeError(f"--lake {args.lake}: no such lake or release folder")
    if bool(args.episode_id) == bool(args.where):
        raise AffordlakeError("give an EPISODE_ID or --where, not both or neither")
    written = view(
        args.lake,
        episode_id=args.episode_id,
        where=args.where,
        limit=args.limit,
        save=args.save,
        web=args.web,
        model=args.model,
        ycb_dir=args.ycb_dir,
    )
    for path in written:
        print(f"saved {path}")
    return 0
