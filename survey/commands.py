"""CLI subcommands of this part (registered by affordlake.cli; no heavy imports here)."""

from __future__ import annotations

import argparse
import ipaddress
import os
from collections.abc import Mapping
from pathlib import Path

from affordlake.cli_args import add_lake, add_report_format, add_summary, print_summary
from affordlake.errors import AffordlakeError
from affordlake.schemas.interchange import CROWD_VERSIONS, DEFAULT_CROWD_VERSION, SOURCES
from affordlake.survey.deploy_commands import register_deploy


def _attention_check(text: str) -> tuple[str, frozenset[str]]:
    episode, sep, labels = text.partition("=")
    if not sep or not episode or not labels:
        raise argparse.ArgumentTypeError("expected EPISODE_ID=LABEL[,LABEL...]")
    return episode, frozenset(x.strip() for x in labels.split(",") if x.strip())


ADMIN_TOKEN_ENV = "AFFORDLAKE_SURVEY_ADMIN_TOKEN"


def _refuse_secret(_: str) -> str:
    """``--admin-token VALUE``: refused, since every user of the machine sees argv in ``ps``."""
    raise AffordlakeError(
        "--admin-token: a secret given on the command line is visible to every user (ps);"
        f" set ${ADMIN_TOKEN_ENV} or pass --admin-token-file FILE"
    )


def admin_token(token_file: Path | None, environ: Mapping[str, str]) -> str | None:
    """The admin bearer token: the file's first line (whitespace stripped), else the variable."""
    if token_file is None:
        return environ.get(ADMIN_TOKEN_ENV) or None
    try:
        token = token_file.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise AffordlakeError(f"--admin-token-file {token_file}: cannot read it ({exc})") from exc
    if not token:
        raise AffordlakeError(f"--admin-token-file {token_file}: empty")
    return token


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``survey`` group: simulate, next, serve, export, hit, agreement."""
    group = subparsers.add_parser("survey", help="labels from people: simulated crowd, web, MTurk")
    sub = group.add_subparsers(dest="survey_command", metavar="SUBCOMMAND", required=True)

    p = sub.add_parser(
        "simulate", help="label the lake's episodes with a simulated crowd (a stand-in for people)"
    )
    add_lake(p)
    p.add_argument("--responses", type=int, default=448, help="number of answers (paper: 448)")
    p.add_argument("--seed", type=int, default=0, help="the crowd's seed (same seed, same answers)")
    p.add_argument(
        "--episodes-from",
        type=Path,
        metavar="FILE",
        default=None,
        help="a `survey next` selection file: one answer per listed episode (--responses"
        " ignored), each recorded with the strategy that chose it",
    )
    p.add_argument(
        "--crowd-version",
        choices=CROWD_VERSIONS,
        default=DEFAULT_CROWD_VERSION,
        help="who perceives: image (default: what the video shows, pixels moved and not"
        " hidden by the arm) or logged (the logged physics, as every simulated answer before"
        " 0.3.0); recorded in responses.crowd_version, and select-action --verify judges with"
        " the lake's (docs/simulated-crowd.md)",
    )
    add_summary(p)
    p.set_defaults(func=_simulate)

    register_deploy(sub)

    p = sub.add_parser(
        "serve",
        help="run the web survey (FastAPI + uvicorn)",
        description="Without --platform: the lab mode, on loopback only, the participant"
        " named by ?workerId=. With --platform: a study on the internet (behind a TLS"
        " proxy: docs/deploy-survey.md), sessions held by the server.",
    )
    add_lake(p)
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (the lab mode refuses any but loopback)",
    )
    p.add_argument("--port", type=int, default=8000, help="port to listen on")
    p.add_argument(
        "--attention-check",
        type=_attention_check,
        action="append",
        default=[],
        metavar="EPISODE=LABEL[,LABEL]",
        help="an episode with a known answer; a participant who picks another"
        " canonical label has all their answers marked as failing quality checks",
    )
    p.add_argument(
        "--admin-token-file",
        type=Path,
        metavar="FILE",
        default=None,
        help="enables GET /api/admin/answers with the bearer token this file holds"
        f" (without it: ${ADMIN_TOKEN_ENV}; neither: endpoint off)",
    )
    p.add_argument(
        "--admin-token",
        type=_refuse_secret,
        metavar="TOKEN",
        help=f"refused: a secret on the command line shows in ps; use ${ADMIN_TOKEN_ENV}"
        " or --admin-token-file",
    )
    p.add_argument("--max-responses", type=int, default=10, help="answers per participant")
    p.add_argument(
        "--queue",
        type=Path,
        metavar="FILE",
        default=None,
        help="a `survey next` selection file: serve only its episodes, one new answer each",
    )
    p.add_argument(
        "--log-level",
        default="info",
        choices=("critical", "error", "warning", "info", "debug", "trace"),
        help="uvicorn's log level",
    )
    _register_study_options(p)
    p.set_defaults(func=_serve)

    p = sub.add_parser(
        "invite",
        help="print N signed invite links for `survey serve --platform invite`",
    )
    add_lake(p)
    p.add_argument("--n", type=int, required=True, metavar="N", help="links to print")
    p.add_argument(
        "--base-url",
        default="http://127.0.0.1:8000/",
        help="the study's public URL (the links are BASE?invite=...)",
    )
    _add_secret_file(p)
    p.set_defaults(func=_invite)

    p = sub.add_parser(
        "status", help="the web survey's sessions, answers, work times and refused requests"
    )
    add_lake(p)
    p.add_argument(
        "--abandoned-after",
        type=float,
        default=60.0,
        metavar="MIN",
        help="an unfinished session idle this many minutes counts as abandoned",
    )
    add_report_format(p)
    p.set_defaults(func=_status)

    p = sub.add_parser("export", help="ingest the web survey's new answers into the lake")
    add_lake(p)
    p.add_argument(
        "--allow-rejects",
        action="store_true",
        help="ingest the accepted answers even when some are rejected",
    )
    add_summary(p)
    p.set_defaults(func=_export)

    p = sub.add_parser("hit", help="write an MTurk HIT input CSV and question template")
    add_lake(p)
    p.add_argument("--out", required=True, help="folder for hit-input.csv and hit-template.html")
    p.add_argument("--video-base-url", required=True, help="where the lake's videos/ are hosted")
    p.add_argument(
        "--episodes-from",
        type=Path,
        metavar="FILE",
        default=None,
        help="a `survey next` selection file: one HIT row per listed episode, in its order",
    )
    p.set_defaults(func=_hit)

    p = sub.add_parser("agreement", help="Krippendorff's alpha and aggregated labels per episode")
    add_lake(p)
    p.add_argument("--source", choices=SOURCES, default=None, help="only responses of this source")
    p.add_argument("--out", default=None, help="write the aggregated labels here as CSV")
    add_report_format(p)
    p.set_defaults(func=_agreement)


def _add_secret_file(p: argparse.ArgumentParser) -> None:
    from affordlake.survey.platforms import SECRET_ENV

    p.add_argument(
        "--secret-file",
        type=Path,
        metavar="FILE",
        default=None,
        help=f"the invite links' HMAC secret (first line; without it: ${SECRET_ENV})",
    )


def _register_study_options(p: argparse.ArgumentParser) -> None:
    from affordlake.survey.guards import RATE_PER_IP, RATE_PER_SESSION, READ_TIMEOUT_S
    from affordlake.survey.platforms import PLATFORMS

    p.add_argument(
        "--platform",
        choices=PLATFORMS,
        default=None,
        help="run a study on the internet: sessions from Prolific's or MTurk's URL"
        " parameters, or from signed invite links (needs --consent)",
    )
    p.add_argument(
        "--consent", type=Path, metavar="FILE", default=None, help="consent text (.md or .html)"
    )
    p.add_argument(
        "--completion-code",
        default=None,
        metavar="CODE",
        help="Prolific's completion code (the page redirects to Prolific with it when done)",
    )
    _add_secret_file(p)
    p.add_argument(
        "--proxy-headers",
        action="store_true",
        help="take the client address from X-Forwarded-For (only from --forwarded-allow-ips)",
    )
    p.add_argument(
        "--forwarded-allow-ips",
        default="127.0.0.1",
        metavar="IPS",
        help="comma-separated proxy addresses trusted for X-Forwarded-For (default: 127.0.0.1)",
    )
    p.add_argument(
        "--rate-per-ip",
        default=RATE_PER_IP,
        metavar="LIMIT",
        help=f"API requests per client address (`limits` notation; default {RATE_PER_IP})",
    )
    p.add_argument(
        "--rate-per-session",
        default=RATE_PER_SESSION,
        metavar="LIMIT",
        help=f"API requests per session (default {RATE_PER_SESSION})",
    )
    p.add_argument(
        "--read-timeout",
        type=float,
        default=READ_TIMEOUT_S,
        metavar="S",
        help="seconds a request's headers, and then its body, may take to arrive"
        f" (default {READ_TIMEOUT_S:g})",
    )
    p.add_argument(
        "--admin-remote",
        action="store_true",
        help="allow /api/admin/answers from other hosts than loopback (off by default)",
    )


def _simulate(args: argparse.Namespace) -> int:
    from affordlake.survey.crowd import simulate_crowd
    from affordlake.survey.crowd_stats import format_stats

    summary = simulate_crowd(
        args.lake,
        responses=args.responses,
        seed=args.seed,
        episodes_from=args.episodes_from,
        crowd_version=args.crowd_version,
    )
    text = (
        f"{format_stats(summary.stats)}\ningested {summary.accepted} simulated responses"
        " (source=simulated: a stand-in for people) from"
        f" {summary.participants} simulated participants, batch {summary.batch_id}"
    )
    print_summary(args, text, summary)
    return 0


def _study(args: argparse.Namespace):
    """The platform study of ``survey serve --platform``, its options checked (None: lab)."""
    from affordlake.survey.app import StudyConfig
    from affordlake.survey.consent import Consent
    from affordlake.survey.platforms import completion_code, read_secret

    if args.platform is None:
        for flag in ("consent", "completion_code", "secret_file"):
            if getattr(args, flag) is not None:
                raise AffordlakeError(f"--{flag.replace('_', '-')} needs --platform")
        if not _is_loopback(args.host):
            raise AffordlakeError(
                f"--host {args.host}: the lab mode listens on loopback only;"
                " a study on the internet needs --platform (docs/survey.md)"
            )
        return None
    if args.consent is None:
        raise AffordlakeError("--platform needs --consent FILE (shown before the first video)")
    code = None
    if args.completion_code is not None:
        code = completion_code(args.completion_code)
    elif args.platform == "prolific":
        raise AffordlakeError("--platform prolific needs --completion-code CODE")
    secret = read_secret(args.secret_file, os.environ) if args.platform == "invite" else None
    if args.platform == "invite" and secret is None:
        from affordlake.survey.platforms import SECRET_ENV

        raise AffordlakeError(f"--platform invite needs --secret-file FILE or ${SECRET_ENV}")
    return StudyConfig(
        platform=args.platform,
        consent=Consent.from_file(args.consent),
        completion_code=code,
        secret=secret,
    )


def _is_loopback(host: str) -> bool:
    try:
        return host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from affordlake.survey.access_log import uvicorn_log_config
    from affordlake.survey.app import create_app
    from affordlake.survey.header_deadline import with_header_timeout

    study = _study(args)
    queue = None
    if args.queue is not None:
        from affordlake.survey.selection_file import read_selection

        queue = read_selection(args.queue).episode_ids
    app = create_app(
        args.lake,
        attention=dict(args.attention_check),
        admin_token=admin_token(args.admin_token_file, os.environ),
        max_responses=args.max_responses,
        queue=queue,
        study=study,
        admin_remote=args.admin_remote,
        rate_per_ip=args.rate_per_ip,
        rate_per_session=args.rate_per_session,
        read_timeout_s=args.read_timeout,
    )
    if study is None:
        print(f"survey at http://{args.host}:{args.port}/?workerId=YOUR_ID  (API docs: /docs)")
    else:
        print(f"{study.platform} study at http://{args.host}:{args.port}/ (put TLS in front)")
    uvicorn.run(
        app,
        host=args.host,
        port=args.port,
        log_level=args.log_level,
        log_config=uvicorn_log_config(),
        proxy_headers=args.proxy_headers,
        forwarded_allow_ips=args.forwarded_allow_ips,
        timeout_keep_alive=5,
        http=with_header_timeout(args.read_timeout),
        server_header=False,
    )
    return 0


def _invite(args: argparse.Namespace) -> int:
    from urllib.parse import urlencode

    from affordlake.survey.platforms import SECRET_ENV, new_invite, read_secret

    if args.n < 1:
        raise AffordlakeError(f"--n {args.n}: at least 1")
    secret = read_secret(args.secret_file, os.environ)
    if secret is None:
        raise AffordlakeError(f"survey invite needs --secret-file FILE or ${SECRET_ENV}")
    sep = "&" if "?" in args.base_url else "?"
    for _ in range(args.n):
        print(f"{args.base_url}{sep}{urlencode({'invite': new_invite(secret)})}")
    return 0


def _status(args: argparse.Namespace) -> int:
    from affordlake.survey.status import format_status, survey_status

    report = survey_status(args.lake, abandoned_after_s=args.abandoned_after * 60)
    print(report.to_json() if args.format == "json" else format_status(report))
    return 0


def _export(args: argparse.Namespace) -> int:
    from affordlake.survey.export import export_answers

    result = export_answers(args.lake, allow_rejects=args.allow_rejects)
    if not result.exported and result.path is None:
        text = "no new web answers to export"
    else:
        text = f"exported {result.exported} web answers ({result.path}), batch {result.batch_id}"
    print_summary(args, text, result)
    return 0


def _hit(args: argparse.Namespace) -> int:
    from affordlake.survey.hit import write_hit

    only = None
    if args.episodes_from is not None:
        from affordlake.survey.selection_file import read_selection

        only = read_selection(args.episodes_from).episode_ids
    files = write_hit(args.lake, args.out, args.video_base_url, episodes=only)
    for path in files:
        print(path)
    return 0


def _agreement(args: argparse.Namespace) -> int:
    from affordlake.survey.agreement import agreement_report, format_report

    report = agreement_report(args.lake, source=args.source, out=args.out)
    print(report.to_json() if args.format == "json" else format_report(report))
    return 0
