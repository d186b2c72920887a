"""The ``npml`` command line.

Errors in the arguments (an unknown section, an output folder that cannot be written, a
negative seed) are reported as one line ``npml reproduce: error: ...`` with exit status 2
before any work starts; an interrupt (Ctrl-C) exits with status 130 and leaves the page
written so far, and the cache lets the next run resume.
"""

from __future__ import annotations

import argparse
import sys

from . import __version__


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed must be an integer >= 0; got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--seed must be an integer >= 0; got {value}")
    return value


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--jobs must be an integer >= 1; got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"--jobs must be an integer >= 1; got {value}")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="npml",
        description="Non-parametric machine learning for robotics and data analysis.",
    )
    parser.add_argument("--version", action="version", version=f"npml {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    rep = sub.add_parser(
        "reproduce",
        help="reproduce the research report (HTML page + results.json)",
        description="Run the report reproductions and write DIR/index.html, PNG figures "
        "and DIR/results.json (rewritten after every experiment). Experiments whose code, "
        "settings and seed are unchanged are taken from DIR/.cache.",
    )
    rep.add_argument(
        "sections",
        nargs="*",
        metavar="SECTION",
        help="report sections (or SECTION/EXPERIMENT) to run (default: all available)",
    )
    rep.add_argument(
        "--quick",
        action="store_true",
        help="smaller data and fewer repeats (minutes, not tens of minutes)",
    )
    rep.add_argument(
        "--out", default="npml-report", metavar="DIR", help="output folder (default: %(default)s)"
    )
    rep.add_argument("--seed", type=_seed, default=0, metavar="N", help="random seed (>= 0)")
    rep.add_argument(
        "--jobs",
        type=_jobs,
        default=None,
        metavar="N",
        help="experiments computed at a time (default: the number of cores)",
    )
    rep.add_argument("--no-cache", action="store_true", help="recompute every experiment")
    rep.add_argument("--no-progress", action="store_true", help="hide progress bars")
    rep.add_argument("--list", action="store_true", help="list sections and experiments")
    return parser


def _list() -> int:
    from .experiments import SECTIONS, available_sections, experiments_for

    for section in available_sections():
        print(f"{section}: {SECTIONS[section]}")
        for exp in experiments_for(section):
            print(f"  {exp.key}: {exp.title}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from .experiments import SelectionError, reproduce
    from .experiments._report import check_output_folder, select
    from .experiments._runner import available_cores

    prog = "npml reproduce"
    try:  # every argument is checked before any work starts
        select(args.sections or None)
        check_output_folder(args.out)
    except (SelectionError, ValueError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    try:
        record = reproduce(
            args.sections or None,
            out=args.out,
            quick=args.quick,
            seed=args.seed,
            show_progress=not args.no_progress,
            use_cache=not args.no_cache,
            n_jobs=args.jobs or available_cores(),
        )
    except KeyboardInterrupt:
        print(
            f"\n{prog}: interrupted; the page so far is in {args.out}/index.html "
            "(run the same command again to resume from the cache)",
            file=sys.stderr,
        )
        return 130
    print(
        f"[npml reproduce] wrote {args.out}/index.html and results.json "
        f"in {record['seconds']:.0f} s"
    )
    if record["failed"]:
        print(
            f"{prog}: error: {len(record['failed'])} experiment(s) failed: "
            + ", ".join(record["failed"]),
            file=sys.stderr,
        )
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``npml`` command."""
    args = _parser().parse_args(argv)
    try:
        if args.list:
            return _list()
        return _reproduce(args)
    except BrokenPipeError:  # e.g. `npml reproduce --list | head`
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
