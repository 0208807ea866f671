"""The ``fusionkit`` command.

Exit codes: 0 ok; 1 an unexpected failure (traceback only with ``--debug``);
2 bad input or usage, with a one-line message naming ``FILE:LINE`` or the config path.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from fusionkit import __version__
from fusionkit.errors import InputError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError(f"usage: {self.prog}: {message}")


def _common(p: argparse.ArgumentParser, sets: bool = True) -> None:
    if sets:
        p.add_argument(
            "--set",
            dest="overrides",
            action="append",
            default=[],
            metavar="PATH=VALUE",
            help="override a config value (dotted path, value parsed as YAML); repeatable",
        )
    p.add_argument("--disable", action="append", default=[], metavar="PLUGIN", help="do not load this plugin")
    p.add_argument(
        "-p",
        dest="pflags",
        action="append",
        default=[],
        metavar="no:PLUGIN",
        help="pytest-style block: -p no:NAME",
    )
    p.add_argument("--debug", action="store_true", help="show tracebacks of unexpected failures")


def _disabled(args: argparse.Namespace) -> list[str]:
    out = list(args.disable)
    for flag in args.pflags:
        if not flag.startswith("no:"):
            raise InputError(f"-p {flag}: expected -p no:PLUGIN")
        out.append(flag[3:])
    return out


# --- commands ---------------------------------------------------------------------------------
def cmd_plugins(args: argparse.Namespace) -> int:
    from fusionkit.manager import get_registry
    from fusionkit.plugin import SLOTS

    registry = get_registry(disable=_disabled(args))
    rows = [
        {
            "slot": spec.slot,
            "name": spec.name,
            "plugin": prov.plugin,
            "distribution": prov.dist,
            "version": prov.version,
            "summary": spec.summary,
        }
        for spec, prov in registry.specs()
    ]
    if args.json:
        print(json.dumps({"fusionkit": __version__, "components": rows}, indent=2))
        return 0
    for slot in SLOTS:
        print(f"{slot}:")
        items = [r for r in rows if r["slot"] == slot]
        if not items:
            print("  (none installed)")
        for r in items:
            print(f"  {r['name']:<22} {r['distribution']} {r['version']:<8} {r['summary']}")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from fusionkit.cli.validate import check_file

    status = 0
    disable = _disabled(args)
    for path in args.config:
        checked = check_file(path, args.overrides, disable)
        what = checked.kind + (f", {checked.detail}" if checked.detail else "")
        if checked.problems:
            for line in checked.problems:
                print(line, file=sys.stderr)
            status = 2
            continue
        print(f"{path}: ok ({what})" if len(args.config) > 1 else f"ok ({what})")
    return status


def cmd_schema(args: argparse.Namespace) -> int:
    from fusionkit.config.schema import config_schema
    from fusionkit.manager import get_registry
    from fusionkit.plugin import SLOTS

    registry = get_registry(disable=_disabled(args))
    schema = config_schema(registry)
    if args.slot:
        if args.slot not in SLOTS:
            raise InputError(f"schema {args.slot}: unknown slot, expected one of {', '.join(SLOTS)}")
        schema = {
            "title": f"fusionkit {args.slot} components",
            "oneOf": [
                {**spec.params.model_json_schema(), "title": spec.name, "description": spec.summary}
                for spec, _ in registry.specs(args.slot)
            ],
        }
    print(json.dumps(schema, indent=2))
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from fusionkit.cli.progress import RunProgress
    from fusionkit.engine.run import run_config

    report = run_config(
        Path(args.config), args.overrides, Path(args.out), disable=_disabled(args), argv=list(sys.argv),
        progress=RunProgress(),
    )  # fmt: skip
    from fusionkit.engine.run import summary_lines

    for line in summary_lines(report):
        print(line)
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from fusionkit.sim.simulate import cmd_simulate as run

    return int(run(Path(args.scenario), Path(args.out), args.seed, args.overrides))


def cmd_bench(args: argparse.Namespace) -> int:
    from fusionkit.cli.bench import cmd_bench as run

    return int(run(args))


def cmd_ablate(args: argparse.Namespace) -> int:
    from fusionkit.study.ablate import cmd_ablate as run

    return int(
        run(Path(args.file), Path(args.out), args.backend, args.scheduler, args.workers, args.overrides)
    )


def cmd_report(args: argparse.Namespace) -> int:
    from fusionkit.study.report import cmd_report as run

    return int(run(Path(args.run_dir)))


def cmd_compare(args: argparse.Namespace) -> int:
    from fusionkit.study.report import cmd_compare as run

    return int(run(Path(args.run_a), Path(args.run_b), Path(args.out) if args.out else None))


def cmd_export(args: argparse.Namespace) -> int:
    from fusionkit.study.export import cmd_export as run

    return int(run(Path(args.run_dir), args.format, args.smoothed, Path(args.out) if args.out else None,
                   args.spacing_m))  # fmt: skip


def cmd_allan(args: argparse.Namespace) -> int:
    from fusionkit.eval.allan import cmd_allan as run

    return int(run(Path(args.file), args.json, Path(args.plot) if args.plot else None))


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fusionkit", description="Plugin-based INS/GPS fusion for land vehicles.")
    parser.add_argument("--version", action="version", version=f"fusionkit {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of unexpected failures")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("plugins", help="list every slot and its providers")
    p.add_argument("--json", action="store_true")
    _common(p, sets=False)
    p.set_defaults(func=cmd_plugins)

    p = sub.add_parser(
        "validate", help="check run configs, scenarios, ablations: ok (KIND), or every problem"
    )
    p.add_argument("config", nargs="+")
    _common(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("schema", help="JSON Schema of the config (or of one slot's components)")
    p.add_argument("slot", nargs="?")
    _common(p, sets=False)
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("run", help="assemble the pipeline from CONFIG and run it")
    p.add_argument("config")
    p.add_argument("--out", required=True, metavar="DIR")
    _common(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("simulate", help="simulate a drive from a scenario into native CSV files")
    p.add_argument("scenario")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--seed", type=int, default=None)
    _common(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("bench", help="time the mechanization and the navigator")
    p.add_argument("--json", action="store_true")
    p.add_argument("--duration-s", type=float, default=3600.0, help="simulated drive length [s]")
    p.add_argument("--samples", type=int, default=5_000_000, help="IMU samples for the mechanization bench")
    p.add_argument("--what", choices=["all", "mechanization", "navigator", "readers", "e2e"], default="all")
    p.add_argument(
        "--drive", action="append", default=None, metavar="NAME",
        help="e2e: a drive to run (repeatable; default the 1 h drives; 24h_gnss1 on request)",
    )
    p.add_argument("--work-dir", default=None, metavar="DIR", help="e2e: keep the simulated drives here")
    p.add_argument("--repeat", type=int, default=1, help="e2e: runs per drive, the fastest reported")
    p.add_argument(
        "--clock", choices=["wall", "cpu"], default="wall",
        help="e2e: split wall time, or CPU time (steadier on a shared machine)",
    )
    _common(p)
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("ablate", help="run an ablation (grid of overrides x seeds)")
    p.add_argument("file")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--backend", choices=["pool", "dask"], default="pool")
    p.add_argument("--scheduler", default=None, metavar="ADDR")
    p.add_argument("--workers", type=int, default=None)
    _common(p)
    p.set_defaults(func=cmd_ablate)

    p = sub.add_parser("report", help="plots and a page for a run directory (extra: plot)")
    p.add_argument("run_dir")
    _common(p, sets=False)
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("compare", help="overlay two runs (extra: plot)")
    p.add_argument("run_a")
    p.add_argument("run_b")
    p.add_argument("--out", default=None)
    _common(p, sets=False)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("export", help="the trajectory, outages and GNSS fixes for map tools")
    p.add_argument("run_dir")
    p.add_argument("--format", required=True, choices=["geojson", "kml", "gpx"])
    p.add_argument("--smoothed", action="store_true", help="export trajectory_smoothed.csv")
    p.add_argument("--out", default=None, metavar="FILE", help="default RUN_DIR/trajectory[_smoothed].EXT")
    p.add_argument("--spacing-m", type=float, default=1.0, metavar="M",
                   help="thin the line: one point per M metres driven (0: every row)")  # fmt: skip
    _common(p, sets=False)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("allan", help="Allan deviation of a static IMU recording")
    p.add_argument("file")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot", default=None, metavar="PNG")
    _common(p, sets=False)
    p.set_defaults(func=cmd_allan)
    return parser


def _single_threaded_blas() -> None:
    """The filter's matrices are 15 x 15: BLAS threads only spin and steal the other core (an
    ablation runs one process per core). Set before numpy is imported; the user's values win."""
    import os

    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``fusionkit`` command; returns the exit code."""
    _single_threaded_blas()
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        func: Callable[[argparse.Namespace], Any] = args.func
        return int(func(args) or 0)
    except InputError as exc:
        for line in str(exc).splitlines() or ["bad input"]:
            print(f"fusionkit: {line}" if line.startswith("usage:") else line, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fusionkit: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:  # noqa: BLE001 - the one place unexpected failures are caught
        if debug:
            raise
        print(
            f"fusionkit: unexpected failure: {type(exc).__name__}: {exc} (run with --debug for a traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
