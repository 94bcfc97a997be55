"""``cpsnav sweep SPEC.yaml --out DIR``: many lockstep runs from one YAML spec, on Dask distributed.

The spec gives worlds (names, globs, generated with seeds), guidance modes, control laws, loss
settings, seeds and overrides of any config key (``params: {guidance.kappa1_radps: [0.4, 0.8]}``),
as a full product or an explicit list of runs (``docs/sweeps.md``). ``SPEC`` may also be a preset:
``suite`` (the scenario suite of ``cpsnav sim --suite``) or ``quick``.

``--workers N`` starts a local Dask cluster of N processes (default: one per core; ``0`` runs in
this process without Dask); ``--scheduler tcp://HOST:8786`` uses a running cluster (SLURM via
dask-jobqueue, Kubernetes, ``dask scheduler`` + ``dask worker``). Every finished run goes to
``DIR/journal.jsonl`` at once, so a sweep interrupted with Ctrl-C (exit 130) resumes where it
stopped when run again; at the end ``DIR/results.csv`` (+ ``results.parquet`` with pyarrow),
``DIR/summary.txt`` and ``DIR/heatmap.png``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from cpsnav.cli._args import int_range

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser("sweep", help="many lockstep runs from a YAML spec, on Dask distributed",
                       description=__doc__.splitlines()[0])
    p.add_argument("spec", metavar="SPEC.yaml", help="sweep spec file, or a preset name (suite, quick)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="results directory (resumes if it exists)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int_range(0, 1024, "a number of worker processes"), default=None, metavar="N",
                   help="local cluster of N worker processes (default: all cores; 0: in this process)")
    g.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786", help="address of a running Dask scheduler")
    p.add_argument("--retry-failed", action="store_true", help="run again the runs that failed before")
    p.add_argument("--dry-run", action="store_true", help="print the number of runs (and how many are done) only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plot", action="store_true", help="no heatmap")
    p.set_defaults(func=run)


def run(args) -> int:
    from cpsnav.cli import CliError
    from hil.sweep import expand, load_spec, read_journal, run_sweep

    if args.out.exists() and not args.out.is_dir():
        raise CliError(f"--out: {args.out} exists and is not a directory")
    if args.scheduler is not None and not args.scheduler.strip():
        raise CliError("--scheduler: empty address")
    spec, base = load_spec(args.spec)
    runs = expand(spec, base)
    if args.dry_run:
        done = read_journal(args.out / "journal.jsonl")
        print(f"{len(runs)} runs, {sum(r['key'] in done for r in runs)} already done in {args.out}")
        return 0
    res = run_sweep(runs, args.out, workers=args.workers, scheduler=args.scheduler, retry_failed=args.retry_failed,
                    progress=not args.no_progress and sys.stderr.isatty(), plot=not args.no_plot)
    if res.interrupted:
        print(f"cpsnav sweep: interrupted: {len(res.rows)}/{len(runs)} runs done (journal {args.out / 'journal.jsonl'});"
              f" run the same command again to resume", file=sys.stderr)
        return 130
    from hil.sweep import format_summary

    print(format_summary(res.summary, res.totals))
    print(f"\n{len(runs)} runs: {res.ran} ran, {res.skipped} already done, "
          f"{sum(bool(r.get('error')) for r in res.rows)} failed")
    for f in res.files:
        print(f"  {f}")
    return 0
