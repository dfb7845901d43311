"""The ``workbench`` command line: ``run`` and ``check`` a scene file."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import traceback
from pathlib import Path

from workbench.core.failures import INTERRUPTED_STATUS, SIGNAL_NAMES, InputError
from workbench.core.prepare import prepare


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="workbench", description="Shelled-microbubble mechanics workbench")
    commands = parser.add_subparsers(dest="command", required=True)
    for name, text in (("run", "run a scene"), ("check", "validate a scene without running it")):
        sub = commands.add_parser(name, help=text)
        sub.add_argument("scene", type=Path, help="scene file (TOML)")
        sub.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                         help="override a dotted scene key, e.g. --set material.poisson_ratio=0.45")
        sub.add_argument("--accuracy", metavar="PRESET",
                         help="accuracy preset draft|standard|fine (the same as --set solver.accuracy=PRESET)")
        sub.add_argument("--allow-large", action="store_true",
                         help="run even what the cost estimate says cannot finish here (memory, time steps, index range)")
        if name == "run":
            sub.add_argument("--out", type=Path, help="output directory (default: output.directory or results/<name>)")
            sub.add_argument("--quiet", action="store_true", help="no progress on stdout (run.log still gets it)")
            sub.add_argument("--resume", action="store_true",
                             help="continue a killed run in --out DIR from its last checkpoint (output.checkpoint_every)")
    sweep = commands.add_parser("sweep", help="run a parameter sweep (cases spread over the MPI ranks)")
    sweep.add_argument("sweep", type=Path, help="sweep file (TOML): base scene(s) and values of dotted keys")
    sweep.add_argument("--out", type=Path, help="output directory (default: results/<sweep file stem>)")
    sweep.add_argument("--allow-large", action="store_true",
                       help="run even what the cost estimate says cannot finish here (memory, time steps, index range)")
    study = commands.add_parser("study", help="studies of the workbench itself").add_subparsers(dest="kind", required=True)
    accuracy = study.add_parser("accuracy", help="error against cost on a ladder of resolutions (README: What accuracy costs)")
    accuracy.add_argument("scenes", type=Path, nargs="+", metavar="SCENE", help="scene file(s): inflation, collapse, modes")
    accuracy.add_argument("--out", type=Path, help="output directory (default: results/accuracy/<scene name>)")
    accuracy.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                          help="override a scene key on every level")
    accuracy.add_argument("--family", dest="families", action="append", default=[], metavar="NAME",
                          help="run only this family of the ladder (repeatable)")
    accuracy.add_argument("--ranks", type=int, default=1, help="MPI ranks of each level (mpirun -n RANKS)")
    accuracy.add_argument("--readme", type=Path, metavar="README",
                          help="rewrite the region between <!-- accuracy:begin --> and <!-- accuracy:end --> of this file "
                               "with the tables; the plots and ladders go beside it (docs/accuracy/README.md)")
    return parser


#: Exit statuses other than 0 (success), 1 (a study failed: its summary says why) and the interrupted runs'
#: (failures.INTERRUPTED_STATUS).
USER_ERROR = 2  # bad input: a scene key, a path, a checkpoint that is not the scene's
BUG = 70  # an exception the workbench did not expect (sysexits' EX_SOFTWARE); the traceback is printed


def main(argv: list[str] | None = None) -> int:
    """The command line; every error ends every rank, with one line (a traceback only for a bug)."""
    args = _parser().parse_args(argv)
    logging.disable(logging.INFO)  # the JIT compiler logs every build at INFO
    from mpi4py import MPI

    comm = MPI.COMM_WORLD

    def say(message: str, stream=sys.stdout) -> None:
        if comm.rank == 0:
            print(message, file=stream, flush=True)

    try:
        return _command(args, comm, say)
    except InputError as error:  # raised alike on every rank: validation and on_rank_0 decisions are collective
        say(f"error: {error}", sys.stderr)
        return USER_ERROR
    except KeyboardInterrupt:
        say(f"interrupted by {SIGNAL_NAMES[signal.SIGINT]}", sys.stderr)
        return _end_all_ranks(comm, INTERRUPTED_STATUS[signal.SIGINT])
    except OSError as error:  # the file system refused a write or read the run needed
        _say_on_any_rank(comm, f"error: {error.filename or ''}: {error.strerror or error}")
        return _end_all_ranks(comm, USER_ERROR)
    except Exception as error:  # noqa: BLE001 - the one place a bug is reported
        traceback.print_exc()
        _say_on_any_rank(comm, f"error: internal error ({type(error).__name__}), a bug in the workbench rather than in "
                               f"the scene: please report it with the traceback above and the scene file")
        return _end_all_ranks(comm, BUG)


def _say_on_any_rank(comm, message: str) -> None:
    """One line on stderr from the rank that failed (the others may not know), naming it when it is not rank 0."""
    prefix = f"[rank {comm.rank}] " if comm.size > 1 and comm.rank else ""
    print(prefix + message, file=sys.stderr, flush=True)


def _end_all_ranks(comm, status: int) -> int:
    """``status`` for the caller; under MPI every rank is ended now, since the others may wait in a collective."""
    if comm.size > 1:
        sys.stdout.flush()
        sys.stderr.flush()
        comm.Abort(status)
    return status


def _command(args: argparse.Namespace, comm, say) -> int:
    """Dispatch one command; user errors are raised as InputError."""
    if args.command == "sweep":
        return _sweep(args, comm, say)
    if args.command == "study":
        from workbench.core.accuracy import study_accuracy_command

        return study_accuracy_command(args, comm, say)
    if args.accuracy is not None:
        args.overrides.append(f"solver.accuracy={args.accuracy!r}")
    try:
        prepared = prepare(args.scene, args.overrides, allow_large=args.allow_large)
    except ValueError as error:  # a study's physical checks raise ValueError: the same one line
        raise InputError(str(error)) from None
    finally:  # importing gmsh (in prepare) makes Ctrl-C kill the process outright: back to KeyboardInterrupt
        signal.signal(signal.SIGINT, signal.default_int_handler)
    scene, study = prepared.scene, prepared.study
    if args.command == "check":
        derived = ", ".join(f"{key} = {value:.6g}" for key, value in scene.derived().items())
        effects = ", ".join(scene.effects_active) or "none"
        say(f"{args.scene}: ok ({scene.study.type}; {derived}; effects: {effects}; cost: {prepared.cost.describe()})")
        return 0
    from workbench.core.runner import run_scene

    directory = args.out or scene.output_dir
    if args.resume:
        from workbench.solvers.checkpoint import check_resumable

        try:
            if not study.checkpoints:
                raise ValueError(f"{args.scene}: --resume: study {scene.study.type!r} writes no checkpoints")
            check_resumable(directory, scene.to_toml())
        except ValueError as error:
            raise InputError(str(error)) from None
    return run_scene(scene, study, directory, comm, quiet=args.quiet, argv=sys.argv, resume=args.resume)


def _sweep(args: argparse.Namespace, comm, say) -> int:
    """``workbench sweep``: validate every case (exit 2 on bad input), then run the missing ones."""
    from workbench.core.sweep import SweepError, load_sweep, run_sweep

    try:
        sweep = load_sweep(args.sweep, allow_large=args.allow_large)
    except SweepError as error:
        raise InputError(str(error)) from None
    say(f"sweep {sweep.name}: {len(sweep.cases)} cases, {sweep.parallel} over {comm.size} rank(s)")
    return run_sweep(sweep, args.out or Path("results") / sweep.name, comm, say)
