"""`quadplan bench`, `report` and `export`: the benchmark harness's commands."""

from __future__ import annotations


def _cmd_bench(args) -> int:
    from ..bench.sweep import bench

    c = bench(args.config, args.db, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
              retry_failed=args.retry_failed, quiet=args.quiet, dry_run=args.dry_run)
    if not args.dry_run and not args.quiet:
        print(f"{c['done']} runs stored in {args.db} ({c['skipped']} already there, {c['failed']} without a "
              f"solution or crashed" + (f", {c['elsewhere']} done by another sweep on this database"
                                        if c.get("elsewhere") else "") + f") in {c['seconds']:.1f} s")
    return 0


def _cmd_report(args) -> int:
    from ..bench.report import write_report

    files = write_report(args.db, args.out, baseline=args.baseline)
    from ..bench.report import software_table

    for sweep, started, host, cpu, python, packages in software_table(args.db):
        print(f"sweep {sweep} started {started} on {host} ({cpu}), Python {python}: {packages}")
    print(f"wrote {', '.join(str(f) for f in files)}")
    return 0


def _cmd_export(args) -> int:
    from ..bench.export import export
    from ..outputs import check_out

    check_out(args.out)  # a name too long, a file, an unwritable place: one line before the database is read
    files = export(args.db, args.format, args.out)
    print(f"wrote {', '.join(str(f) for f in files)}")
    return 0
