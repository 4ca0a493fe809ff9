"""``wmm sweep`` and ``wmm sweep-report``: studies on Dask, and their summaries."""

from __future__ import annotations

from pathlib import Path

import click

from wmm.exceptions import WmmError


@click.command()
@click.argument("spec", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="The study's directory (its Parquet rows; rerun into it to go on).")
@click.option("--workers", default=None, type=click.IntRange(min=1),
              help="Worker processes of the local Dask cluster [default: the cores].")
@click.option("--scheduler", default=None,
              help="Submit to a running Dask scheduler, e.g. tcp://host:8786.")
@click.option("--retries", default=2, show_default=True, type=click.IntRange(min=0),
              help="Reschedule a run whose worker dies this many times, then fail it.")
@click.option("--batch-size", default=16, show_default=True, type=click.IntRange(min=1),
              help="Rows written together, as one Parquet part (a part is also written when "
                   "its oldest row has waited --flush-seconds).")
@click.option("--flush-seconds", default=5.0, show_default=True,
              type=click.FloatRange(min=0.0, min_open=True),
              help="Longest time a finished row waits to be written [s].")
@click.option("--progress/--no-progress", default=True, show_default=True)
@click.option("--max-runs", default=None, type=click.IntRange(min=1),
              help="The most runs the study may have [default: the spec's max_runs, or "
                   "100000].")
def sweep(spec: Path, out_dir: Path, workers: int | None, scheduler: str | None, retries: int,
          batch_size: int, flush_seconds: float, progress: bool, max_runs: int | None) -> None:
    """Run a study (a TOML spec) on Dask; its rows go to a Parquet dataset in --out."""
    from wmm import studies

    try:
        study = studies.load_spec(spec, max_runs=max_runs)
    except WmmError as exc:
        raise click.BadParameter(str(exc), param_hint="SPEC") from exc
    try:
        path = studies.run(study, out_dir, workers=workers, scheduler=scheduler,
                           retries=retries, batch_size=batch_size, flush_seconds=flush_seconds,
                           progress=progress, echo=click.echo)
    except (studies.StudyMismatchError, studies.StudyLockedError) as exc:
        raise click.UsageError(str(exc)) from exc
    except WmmError as exc:
        raise click.BadParameter(str(exc)) from exc
    except OSError as exc:  # e.g. a scheduler that cannot be reached
        click.echo(f"error: {exc}", err=True)
        raise SystemExit(1) from None
    except KeyboardInterrupt as exc:
        click.echo(f"error: interrupted ({str(exc) or 'Ctrl-C'}); the finished runs are stored in "
                   f"{out_dir}: rerun the same command to go on", err=True)
        raise SystemExit(130) from None
    frame = studies.load(out_dir)
    failed = int((frame["status"] != "completed").sum()) if len(frame) else 0
    click.echo(f"wrote {path} ({len(frame)} rows, {failed} not completed); "
               f"`wmm sweep-report {out_dir}` summarizes it")


@click.command("sweep-report")
@click.argument("study", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--metric", default="ee_error_max_after_transient", show_default=True,
              help="The metric the tables and figures summarize.")
@click.option("--no-plots", is_flag=True, help="Write the CSV tables only.")
def sweep_report(study: Path, metric: str, no_plots: bool) -> None:
    """Summarize a study: tables by axis and controller (CSV) and figures (PNG)."""
    from wmm.studies import report

    try:
        written = report.write(study, metric=metric, plots=not no_plots)
    except WmmError as exc:
        raise click.BadParameter(str(exc), param_hint="STUDY/--metric") from exc
    click.echo(report.text(study, metric=metric))
    for path in written:
        click.echo(f"wrote {path}")
