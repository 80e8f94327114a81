"""`formation-designer sweep SPEC.json --out DIR`: many runs on a local Dask cluster or an existing one.

The method (spec, variants, one run -> one row, the cluster) is app.sweeps; this module reads the
spec, checks the folder, shows the progress and writes the files of DIR:

- results.csv, results.parquet: one row per run (app.sweeps: varied values, sample and seed, every
  scalar of summary.json, run_wall_s, worker, error);
- sweep.json: the spec as run, the versions of the programs, where it ran and how long it took;
- sweep.png: the spec's ``plot`` (mean and 95 % interval over the samples when samples > 1);
- runs.jsonl: the journal of finished runs (keyed by a hash of each run's preset): the same command
  started again after an interruption runs only what is missing;
- runs/<run_id>/ (with --keep-runs): preset.json, summary.json and trajectory.csv of each run.
"""
from __future__ import annotations

import io
import json
import logging
import os
import shutil
import sys
import time
from importlib import metadata
from pathlib import Path

from app.arg_types import whole
from app.paths import presets_dir
from core.preset_io import atomic_write

from .common import EXIT_INTERRUPTED, EXIT_OK, PROG, BadInput
from .progress import progress_bar

log = logging.getLogger(__name__)

RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
SWEEP_JSON = "sweep.json"
FIGURE = "sweep.png"
JOURNAL = "runs.jsonl"
RUNS = "runs"
OUR_FILES = (RESULTS_CSV, RESULTS_PARQUET, SWEEP_JSON, FIGURE, JOURNAL)
VERSIONED = ("formation-designer", "numpy", "scipy", "numba", "pydantic", "dask", "distributed", "pandas",
             "pyarrow", "matplotlib")


def add_parser(sub) -> None:
    """Register the `sweep` subcommand on the command line's subparsers."""
    w = sub.add_parser("sweep", help="run a sweep or Monte Carlo study of a preset (Dask: here or on a cluster)",
                       description="Run every variant of a sweep spec (README, 'Sweeps and Monte Carlo'); write "
                       "results.csv, results.parquet, sweep.json and the plot to --out. An interrupted sweep "
                       "resumes when started again with the same spec and folder.")
    w.add_argument("spec", metavar="SPEC.json", help="sweep spec (base preset, vary, samples, perturb, seed, plot)")
    w.add_argument("--out", metavar="DIR", required=True, help="output folder")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)")
    w.add_argument("--workers", type=_workers, metavar="N",
                   help="worker processes of the local cluster (default: one per core; 0: in this process)")
    w.add_argument("--force", action="store_true", help="start over in a folder that holds another sweep's results")
    w.add_argument("--keep-runs", action="store_true",
                   help="also keep each run's preset, summary and trajectory in DIR/runs/<id>/")


_workers = whole("a number of workers", 0, 1024)


def versions() -> dict[str, str | None]:
    """The installed versions of the programs a sweep's numbers depend on (None: not installed)."""
    out: dict[str, str | None] = {"python": sys.version.split()[0]}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _read_spec(path: str):
    p = Path(path)
    try:
        if not p.is_file():
            raise BadInput(f"{path}: " + ("is a folder, not a sweep spec" if p.is_dir() else "does not exist"))
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise BadInput(f"{path}: cannot be read ({getattr(e, 'strerror', None) or e})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise BadInput(f"{path}: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None


def _check_folder(out: Path, spec: dict, force: bool) -> tuple[bool, list[Path]]:
    """(whether out holds an earlier, unfinished or finished, run of this same spec: resume; the files
    --force is to remove). Raises BadInput for a folder of another sweep's results without --force."""
    if out.exists() and not out.is_dir():
        raise BadInput(f"--out: {out} exists and is not a folder")
    if not out.is_dir():
        return False, []
    ours = [n for n in OUR_FILES if (out / n).exists()]
    if not ours:
        return False, []
    earlier = None
    try:
        earlier = json.loads((out / SWEEP_JSON).read_text(encoding="utf-8")).get("spec")
    except (OSError, ValueError, AttributeError):
        pass
    if earlier == spec and (out / JOURNAL).exists() and not force:
        return True, []
    if not force:
        what = "another sweep" if earlier is not None else "files of a sweep"
        raise BadInput(f"--out: the folder {out} holds {what} ({', '.join(ours)}); nothing was overwritten. Use "
                       "--force to start over there, or choose another folder with --out.")
    return False, [out / n for n in ours] + ([out / RUNS] if (out / RUNS).is_dir() else [])


def _write_run(folder: Path, variant, out: dict) -> None:
    from app.outputs import files as outputs
    folder.mkdir(parents=True, exist_ok=True)
    outputs.write_file(folder / "preset.json", variant.preset_json)
    if out.get("summary") is not None:
        outputs.write_summary(folder / outputs.SUMMARY_NAME, out["summary"])
    if out.get("result") is not None:
        outputs.write_trajectory(folder / outputs.TRAJECTORY_NAME, out["result"])


def cmd_sweep(args) -> int:
    """`sweep SPEC.json --out DIR`: validate every variant, run them, write DIR's files; the exit code.
    Bad input raises BadInput (exit 2, nothing written)."""
    from app.sweeps import SweepError, parse_spec, read_journal
    spec = _read_spec(args.spec)
    try:
        plan = parse_spec(spec, search=[Path(args.spec).resolve().parent, presets_dir()])
    except SweepError as e:
        raise BadInput(f"{args.spec}: invalid sweep", *(f"  {ln}" for ln in e.errors)) from None
    if args.scheduler and args.workers is not None:
        raise BadInput("--workers: is for the local cluster; with --scheduler the cluster's own workers run the "
                       "sweep")
    out = Path(args.out)
    resume, stale = _check_folder(out, plan.spec, args.force)
    recorded = read_journal(out / JOURNAL) if resume else {}
    client, cluster = _cluster(args, all(v.run_id in recorded for v in plan.variants))
    try:
        for p in stale:                     # --force: the earlier sweep's files go
            shutil.rmtree(p) if p.is_dir() else p.unlink()
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise BadInput(f"--out: cannot create the folder {out} ({e.strerror or e})") from None
        where = args.scheduler or ("this process" if client is None else
                                   f"local cluster of {len(client.scheduler_info()['workers'])} workers")
        info = {"spec": plan.spec, "runs": len(plan.variants), "where": where, "versions": versions(),
                "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "finished": None}
        atomic_write(out / SWEEP_JSON, json.dumps(info, indent=2) + "\n")
        if resume:
            log.info("Resuming the sweep in %s: %d runs recorded there are not run again.", out, len(recorded))
        t0 = time.perf_counter()
        rows = _run(plan, client, out, bool(args.keep_runs))
        if rows is None:
            return EXIT_INTERRUPTED
        wall = time.perf_counter() - t0
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    return _write_results(plan, rows, out, info, wall, bool(args.keep_runs))


def _cluster(args, nothing_to_run: bool):
    """(client, cluster): None, None when the runs are done in this process (or there are none to do)."""
    from app.sweeps import connect
    if nothing_to_run or args.workers == 0 and not args.scheduler:
        return None, None
    try:
        return connect(args.scheduler, args.workers)
    except (OSError, TimeoutError, ValueError) as e:
        raise BadInput(f"--scheduler: cannot connect to {args.scheduler} ({e})") from None


def _run(plan, client, out: Path, keep: bool) -> list[dict] | None:
    """The plan's rows, with the progress bar on a terminal; None when interrupted (the journal keeps
    the finished runs)."""
    from app.sweeps import run_plan

    def on_result(v, res):
        if keep:
            _write_run(out / RUNS / v.run_id, v, res)
    bar, cb = progress_bar(len({v.run_id for v in plan.variants}), "sweep", unit="run")
    try:
        return run_plan(plan, workers=0 if client is None else None, client=client,
                        journal=out / JOURNAL, keep=keep, progress=cb, on_result=on_result)
    except KeyboardInterrupt:
        bar.close()
        print(f"\n{PROG}: sweep interrupted; the finished runs are recorded in {out / JOURNAL}. "
              "Run the same command again to resume.", file=sys.stderr)
        return None
    finally:
        bar.close()


def _write_results(plan, rows: list[dict], out: Path, info: dict, wall: float, keep: bool) -> int:
    """Write results.csv, results.parquet, the figure and the finished sweep.json; print what was done."""
    from app.sweeps import SweepError, plot_table, resolve_column, to_frame
    from app.sweeps.figure import sweep_figure
    df = to_frame(rows, plan.columns)
    buf = io.StringIO()
    df.to_csv(buf, index=False)
    atomic_write(out / RESULTS_CSV, buf.getvalue())
    pq = io.BytesIO()
    _parquet_safe(df).to_parquet(pq, index=False)
    atomic_write(out / RESULTS_PARQUET, pq.getvalue())
    written = [RESULTS_CSV, RESULTS_PARQUET, SWEEP_JSON, JOURNAL]
    plot = plan.plot
    if plot is not None:
        try:
            plot = {**plot, "y": resolve_column(plot["y"], list(df.columns), "plot.y")}
        except SweepError as e:      # columns unknown before the runs (they all failed): no figure
            log.warning("no %s: %s", FIGURE, e)
            plot = None
    if plot is not None:
        table = plot_table(df, plot, plan.paths)
        atomic_write(out / FIGURE, sweep_figure(table, plot, plan.samples, f"{plan.base.name}: {len(df)} runs"))
        written.append(FIGURE)
    if keep:
        written.append(f"{RUNS}{os.sep}")
    failed = int(df["error"].notna().sum())
    info.update(finished=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), wall_s=wall, failed=failed)
    atomic_write(out / SWEEP_JSON, json.dumps(info, indent=2) + "\n")
    conv = int(df["converged"].fillna(False).astype(bool).sum()) if "converged" in df else 0
    print(f"{len(df)} runs ({info['where']}, {wall:.1f} s): {conv} converged, {failed} failed.\n"
          f"Wrote {out}{os.sep}: {', '.join(written)}")
    return EXIT_OK


def _parquet_safe(df):
    """Columns of mixed Python types (e.g. None and text, or varied lists as JSON) as text for parquet."""
    out = df.copy()
    for c in out.columns:
        if out[c].dtype == object:
            kinds = {type(v) for v in out[c] if v is not None and v == v}
            if len(kinds) > 1 or (kinds and not kinds <= {str, bool}):
                out[c] = out[c].map(lambda v: None if v is None or v != v else str(v))
    return out
