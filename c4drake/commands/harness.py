"""What the commands share: the `--out`, `--set`, `--workers`/`--dask`, `--no-plots` and
`--no-progress` options, the output folder checked and locked before any work, and the
"must be ≥ N" check of a count option."""

from __future__ import annotations

import sys
from pathlib import Path

from c4drake.errors import InputError
from c4drake.io import OutputFolder, output_lock


def add_out(parser, help: str, default=None) -> None:
    parser.add_argument("--out", type=Path, default=default, help=help)


def add_set(parser, help: str = "YAML overrides of the scenario") -> None:
    parser.add_argument("--set", dest="overrides", default=None, metavar="YAML", help=help)


def add_executor(parser) -> None:
    """`--workers N` (a local process pool) and `--dask ADDRESS`."""
    parser.add_argument("--workers", type=int, default=None,
                        help="processes of the local pool (default: the machine's cores)")
    parser.add_argument("--dask", default=None, metavar="ADDRESS",
                        help="run on the Dask scheduler at ADDRESS (needs dask[distributed])")


def add_no_plots(parser, help: str) -> None:
    parser.add_argument("--no-plots", action="store_true", help=help)


def add_no_progress(parser) -> None:
    parser.add_argument("--no-progress", action="store_true", help="no progress report on stderr")


def out_path(args, default: str) -> Path:
    """`--out`, or results/`default` when it is not given."""
    return args.out if args.out is not None else Path("results") / default


def at_least(value, option: str, minimum: int = 1) -> None:
    """InputError unless the count option `option` is ≥ `minimum` (None: not given, accepted)."""
    if value is not None and value < minimum:
        raise InputError(f"{option} {value}: must be ≥ {minimum}")


def in_output_folder(out: Path, files, work) -> int:
    """`work(folder)` with `out` checked and locked first (`OutputFolder`: only `files` may be
    there), the folder committed when it returns; its exit status."""
    with OutputFolder(out, "--out", files) as folder:
        code = work(folder)
        folder.commit()
    return code


def locked(out: Path, work) -> int:
    """`work()` with `out` checked and locked before it starts (`output_lock`)."""
    with output_lock(out, "--out"):
        return work()


def count_progress(what: str, every_twentieth: bool = True):
    """A `progress(done, total)` callback printing "  done of total <what>" on stderr (with
    `every_twentieth`, only each twentieth and the last)."""
    def progress(done, total):
        if not every_twentieth or done == total or done % max(1, total // 20) == 0:
            print(f"  {done} of {total} {what}", file=sys.stderr, flush=True)
    return progress
