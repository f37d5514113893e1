"""Collect a sweep: one tidy table for all its jobs, the paper's figures, Table 2, a summary.

Runs as a Hydra callback when a sweep ends, and as ``dribble-collect SWEEP_DIR`` (or
``python -m dribble.collect``) for sweeps that were interrupted or had failed jobs. A failed or
unfinished job is listed in ``jobs.csv`` with its error; the others are still collected.
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any

import pandas as pd
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from . import columns
from .config import flatten, summarize
from .identity import PLUGIN_KINDS
from .results import ResultFileError, atomic_write_text, file_digest, load_table, read_json, table_meta
from .replicates import pool_ids
from .sweep_table import JobTable, job_table, write_sweep_table
from .store import NOT_IN_JOB_KEY

log = logging.getLogger("dribble")
LAST_SWEEP: dict[str, Any] = {}
SWEEP_TABLES = ("episodes.parquet", "episodes.csv")  # the collected tables, beside the job folders


class CollectError(RuntimeError):
    """A folder that cannot be collected, or a file collection will not touch: one line naming it."""


def is_sweep_dir(path: Path) -> bool:
    """A Hydra sweep folder: its ``multirun.yaml``, or numbered job folders, and no job of its own."""
    path = Path(path)
    if (path / "job.json").exists() or (path / ".hydra").is_dir():
        return False  # a job folder (a single run's, or one job of a sweep)
    return (path / "multirun.yaml").exists() or any((d / ".hydra").is_dir() or (d / "job.json").exists()
                                                     for d in job_dirs(path))


def _written_by_collect(path: Path) -> bool:
    """Whether ``path`` (a sweep table) is absent or a table a collection wrote, so it may be replaced."""
    parquet = path.with_suffix(".parquet")
    if not path.exists():
        return True
    if not parquet.exists():
        return False  # a csv without the collection's parquet beside it
    try:
        meta = table_meta(parquet)
    except (ResultFileError, OSError):
        return False
    return bool(meta.get("collected")) or (meta.get("columns") or [None])[0] == "job"


def _check_rows(d: Path, record: dict, rows: int | None = None) -> str | None:
    """Why a job's table (of ``rows`` rows; None: its file and header only) is not the one its ``job.json``
    vouches for (None: it is)."""
    path = d / "episodes.parquet"
    if record.get("job") is not None and record["job"] != int(d.name):
        return f"{d / 'job.json'} is the record of job {record['job']}, not of job {d.name}"
    expected = (record.get("files") or {}).get("episodes.parquet")
    if expected is not None and file_digest(path) != expected:
        return f"{path} is not the table {d / 'job.json'} recorded (sha256 differs)"
    meta = table_meta(path)
    if record.get("key") is not None and meta.get("key") not in (None, record["key"]):
        return f"{path} was written for config key {meta.get('key')}, {d / 'job.json'} is for {record['key']}"
    if rows is not None and record.get("rows") is not None and rows != record["rows"]:
        return f"{path} has {rows} rows, {d / 'job.json'} recorded {record['rows']}"
    return None


# What a sweep's jobs may differ in without it being a swept value of their results: how a job runs
# and what else it writes (store.NOT_IN_JOB_KEY), Hydra's own keys, and what other columns already say
# (plugin names, label, experiment, profile).
NOT_SWEPT = ("hydra", *NOT_IN_JOB_KEY, "label", "experiment_name", "profile_name",
             *(f"{kind}.name" for kind in PLUGIN_KINDS))


def swept_values(configs: dict[int, dict]) -> dict[str, dict[int, Any]]:
    """The config values that differ between the sweep's jobs: {dotted key: {job: value}}, in config order."""
    flat = {job: {k: v for k, v in flatten(cfg).items()
                  if not any(k == n or k.startswith(n + ".") for n in NOT_SWEPT)} for job, cfg in configs.items()}
    keys = list(dict.fromkeys(k for f in flat.values() for k in f))
    return {k: {job: f.get(k) for job, f in flat.items()} for k in keys
            if len({repr(f.get(k)) for f in flat.values()}) > 1}


def job_dirs(sweep_dir: Path) -> list[Path]:
    """Job folders of a sweep (Hydra numbers them 0, 1, ...), in job order."""
    dirs = [p for p in Path(sweep_dir).iterdir() if p.is_dir() and p.name.isdigit()]
    return sorted(dirs, key=lambda p: int(p.name))


def check_sweep_dir(sweep_dir: Path) -> None:
    """Refuse a folder that is not a sweep's (nothing is written into it)."""
    if not sweep_dir.is_dir() or not is_sweep_dir(sweep_dir):
        raise CollectError(f"{sweep_dir} is not a sweep folder (expected its multirun.yaml or numbered job folders, "
                           "and no job.json of its own)")


MANIFEST = "collection.json"  # which files of the sweep folder one collection wrote, and of which jobs


def collect(sweep_dir: Path, figures: bool = True, into: dict[str, Any] | None = None, csv: bool = False
            ) -> dict[str, Any]:
    """Collect the sweep; ``into`` receives the job summary before the report is drawn, so a
    report that fails cannot hide failed jobs. ``csv`` (``collect.csv``): also ``episodes.csv``.

    One collection's outputs are all or nothing: the previous collection's files (its manifest,
    ``collection.json``, lists them) and temp files of a killed write are removed first, a manifest
    saying ``writing`` stands while this one writes, and the manifest written last lists every file
    it wrote with its size and sha256 and the jobs they describe."""
    sweep_dir = Path(sweep_dir)
    check_sweep_dir(sweep_dir)
    for name in SWEEP_TABLES:
        if not _written_by_collect(sweep_dir / name):
            raise CollectError(f"{sweep_dir / name}: refusing to replace a file a collection did not write")
    clear_collection(sweep_dir)
    before = _files(sweep_dir)
    tables, jobs, configs, records = read_jobs(sweep_dir)
    atomic_write_text(sweep_dir / MANIFEST, json.dumps({"status": "writing", "jobs": [r["job"] for r in jobs]}))
    swept = swept_values(configs)
    pools = pool_ids(configs)
    for row in jobs:  # each swept value as a column, and the configuration the job's runs belong to
        row["configuration"] = pools.get(row["job"])
        row.update({k: values.get(row["job"]) for k, values in swept.items()})
    jobs_df = pd.DataFrame(jobs)
    columns.check(jobs_df.columns, "jobs")
    if len(jobs_df):
        atomic_write_text(sweep_dir / "jobs.csv", jobs_df.to_csv(index=False))
    failed = [f"{r['job']}: {r['status']}: {r['error']}" for r in jobs if r["status"] != "ok"]
    summary: dict[str, Any] = {"sweep_dir": str(sweep_dir), "jobs": len(jobs), "ok": len(jobs) - len(failed),
                               "failed": failed}
    if into is not None:
        into.clear()
        into.update(summary)
    episodes = None
    if tables:  # a configuration's jobs as one job of all its runs, a configuration at a time
        summary["rows"] = write_sweep_table(sweep_dir / "episodes.parquet", tables, pools, swept, csv)
        episodes = sweep_dir / "episodes.parquet"  # the report reads it a configuration at a time
        write_report(sweep_dir, episodes, jobs, figures)
    if "objective" in jobs_df:
        write_study(sweep_dir, jobs_df, list(swept), episodes)
    write_manifest(sweep_dir, before, jobs)
    log.info("collected %s: %d jobs ok, %d failed or unfinished", sweep_dir, summary["ok"], len(failed))
    track(sweep_dir, configs, records, failed=bool(failed))
    return summary


def track(sweep_dir: Path, configs: dict[int, dict], records: dict[int, dict], failed: bool) -> None:
    """Log the ok jobs whose tracker logs at collection (``logger=mlflow``: :mod:`dribble.mlflow_tracking`),
    once the sweep's own files are complete; a tracker's failure says so and that the tables stand."""
    jobs = [(sweep_dir / str(job), records[job], cfg) for job, cfg in sorted(configs.items())
            if ((cfg.get("logger") or {}).get("name")) == "mlflow" and job in records]
    if jobs:
        from .mlflow_tracking import log_sweep

        try:
            log.info("%s", log_sweep(sweep_dir, jobs, failed))
        except Exception as e:
            raise CollectError(f"logger=mlflow: logging the sweep failed ({type(e).__name__}: {summarize(e)}); "
                               f"its tables in {sweep_dir} are complete") from e


def read_jobs(sweep_dir: Path) -> tuple[dict[int, JobTable], list[dict], dict[int, dict], dict[int, dict]]:
    """Every job folder's row of ``jobs.csv``; the tables of the ok ones (each checked against its record,
    not read yet: :mod:`dribble.sweep_table`), their configs and their records."""
    tables, jobs, configs, records = {}, [], {}, {}
    for d in job_dirs(sweep_dir):
        row = {"job": int(d.name), "dir": d.name, "configuration": None, "status": "incomplete", "error": ""}
        record = job_row(d, row)
        if row["status"] == "ok":
            path = d / "episodes.parquet"
            try:
                wrong = _check_rows(d, record)
                if wrong:
                    raise ResultFileError(wrong)
                if (record.get("files") or {}).get("episodes.parquet") is None:
                    rows = len(load_table(path))  # no digest to vouch for it: every page checked here
                else:
                    import pyarrow.parquet as pq

                    rows = pq.ParquetFile(path).metadata.num_rows
                wrong = _check_rows(d, record, rows)
                if wrong:
                    raise ResultFileError(wrong)
                tables[int(d.name)] = job_table(int(d.name), path, rows)
                configs[int(d.name)] = table_meta(path).get("config") or {}
                records[int(d.name)] = record
            except (ResultFileError, FileNotFoundError) as e:
                row.update(status="failed", error=str(e))
            except Exception as e:  # a file parquet cannot read
                row.update(status="failed", error=f"{path}: not a readable table ({type(e).__name__}: {e})")
        jobs.append(row)
    return tables, jobs, configs, records


def job_row(d: Path, row: dict) -> dict | None:
    """Fill a job's ``jobs.csv`` row from its ``job.json``; the record (None without a readable one)."""
    record_path = d / "job.json"
    if not record_path.exists():
        return None
    try:
        record = read_json(record_path)
        if not isinstance(record, dict):
            raise ValueError(f"expected a JSON object, found {type(record).__name__}")
    except (OSError, ValueError) as e:
        row.update(status="failed", error=f"unreadable {record_path}: {e}")
        return None
    family = (record.get("method_identity") or {}).get("family", "")
    row.update(status=record.get("status", "?"), error=record.get("error", ""), method=record.get("method", ""),
               family=family, seconds=record.get("seconds"))
    if record.get("objective") is not None:
        row["objective"] = record["objective"]
    if record.get("pruned_after_runs") is not None:
        row["pruned_after_runs"] = record["pruned_after_runs"]
    return record


def write_report(sweep_dir: Path, episodes: Path, jobs: list[dict], figures: bool) -> None:
    """The report drawn from the collected table (its path)."""
    from .report import report

    families = {r["job"]: r["family"] for r in jobs if r["status"] == "ok" and r.get("family")}
    report(episodes, sweep_dir, figures=figures, families=families)  # Table 2 and the summary even without figures


def _files(sweep_dir: Path) -> dict[str, tuple]:
    """The sweep folder's own files (not its jobs'), each with what changes when it is written again."""
    out = {}
    for p in sweep_dir.iterdir():
        if p.is_file() and not p.name.startswith("."):
            st = p.stat()
            out[p.name] = (st.st_ino, st.st_mtime_ns, st.st_size)
    return out


def clear_collection(sweep_dir: Path) -> None:
    """Remove the previous collection's files (its manifest first, then what it lists) and the temp files
    of killed writes (``results.atomic_writer``'s ``.NAME.XXXX.tmp``), so nothing of it mixes with this one.
    Without a manifest (a collection before manifests, or one killed early) the tables are removed: the
    collection writes them again."""
    manifest = sweep_dir / MANIFEST
    try:
        listed = json.loads(manifest.read_text()).get("files") or {}
    except (OSError, ValueError, AttributeError):
        listed = {}
    manifest.unlink(missing_ok=True)
    for name in [*listed, *SWEEP_TABLES]:
        if "/" not in name and name not in ("multirun.yaml", MANIFEST):
            (sweep_dir / name).unlink(missing_ok=True)
    for tmp in sweep_dir.glob(".*.tmp*"):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)


def write_manifest(sweep_dir: Path, before: dict[str, tuple], jobs: list[dict]) -> None:
    """``collection.json``, last: every file this collection wrote (size, sha256) and the jobs they describe."""
    now = _files(sweep_dir)
    written = sorted(n for n, stamp in now.items() if before.get(n) != stamp and n != MANIFEST)
    atomic_write_text(sweep_dir / MANIFEST, json.dumps({
        "status": "complete", "jobs": [r["job"] for r in jobs], "ok": [r["job"] for r in jobs if r["status"] == "ok"],
        "files": {n: file_digest(sweep_dir / n) for n in written}}, indent=1, sort_keys=True) + "\n")


def _pruned_cell(runs) -> str:
    return "" if pd.isna(runs) else f"{int(runs)} runs"


def write_study(sweep_dir: Path, jobs: pd.DataFrame, swept: list[str], episodes: Path | None) -> None:
    """A search's trials (study.csv, best first) and its best one's test row beside Table 2's (study.md):
    for a sweep whose jobs return an ``objective`` (``hydra/sweeper=optuna_study``: ``experiment=tune_slow_source``, ``tune_dl``)."""
    from . import reference
    from .report import Settings

    trials = jobs[(jobs["status"] == "ok") & jobs["objective"].notna()].copy()
    pruned = trials["pruned_after_runs"].notna() if "pruned_after_runs" in trials else pd.Series(False, trials.index)
    trials["pruned_after_runs"] = trials["pruned_after_runs"].astype("Int64") if pruned.any() else pd.NA
    # complete trials first, best first (a pruned trial's score is over the runs it kept: no rival of theirs)
    trials = trials.assign(_pruned=pruned).sort_values(["_pruned", "objective", "job"], kind="stable")
    atomic_write_text(sweep_dir / "study.csv", trials[["job", *swept, "objective", "pruned_after_runs"]].to_csv(index=False))
    lines = [f"# Study of {sweep_dir.name}", "",
             f"{len(trials)} trials scored of {len(jobs)} jobs ({int(pruned.sum())} pruned); a lower objective is better.",
             ""]
    if len(trials) and not trials["_pruned"].iat[0]:
        best = trials.iloc[0]
        lines += ["## Best trial", "", f"job {int(best['job'])}: "
                  + ", ".join(f"`{k}={best[k]}`" for k in swept) + f"; objective {best['objective']:.4f}", ""]
        lo, hi = Settings.for_sweep(sweep_dir).window
        test = pd.DataFrame()
        if episodes is not None:  # the trial's Table 2 row: its best run's test rows (every run may be tested)
            import pyarrow.parquet as pq

            from .report import configurations

            mine = configurations(pq.read_table(episodes, filters=[("job", "==", int(best["job"]))]).to_pandas())
            tested = next(iter(mine.values())).best_test if mine else pd.DataFrame()
            test = tested[tested["episode"].between(lo, hi)] if len(tested) else tested
        if len(test):
            lines += [f"| test episodes {lo}..{hi} | t_DP (s) | %t_FS |", "|---|---|---|",
                      f"| best trial ({test['method'].iat[0]}) | {test['t_dp'].mean():.2f} ± {test['t_dp'].std():.2f} | "
                      f"{test['pct_t_fs'].mean():.2f} ± {test['pct_t_fs'].std():.2f} |"]
            row = reference.row_index({k: str(test[k].iat[0]) for k in reference.IDENTITY if k in test})
            if row is not None:  # the paper's row of what the trial ran, whatever its label
                p = reference.table2().iloc[row]
                lines.append(f"| Table 2 | {p['t_dp_s']:.2f} ± {p['t_dp_sd']:.2f} | "
                             f"{p['pct_t_fs']:.2f} ± {p['pct_t_fs_sd']:.2f} |")
            lines.append("")
    if len(trials):
        lines += ["## Trials (complete ones first, best first)", "",
                  "| job | " + " | ".join(swept) + " | objective | pruned after |", "|---|" + "---|" * len(swept) + "---|---|"]
        lines += [f"| {int(t['job'])} | " + " | ".join(f"{t[k]:.4g}" if isinstance(t[k], float) else str(t[k])
                                                       for k in swept)
                  + f" | {t['objective']:.4f} | {_pruned_cell(t['pruned_after_runs'])} |" for _, t in trials.iterrows()]
    atomic_write_text(sweep_dir / "study.md", "\n".join(lines) + "\n")


class CollectCallback(Callback):
    """Hydra callback: lock the sweep folder when the sweep starts, collect it when it ends (in the
    launching process).

    The lock (``dribble.locks``) is held from before the first job until the collection is written:
    a second sweep into the same folder fails at once, naming the folder and this process's PID.
    Hydra turns a callback's exception into a warning, so a failed collection is recorded in
    ``LAST_SWEEP["error"]`` and ``dribble.app.main`` exits 1 with it.
    """

    lock: int | None = None

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        from .locks import LockedError, acquire

        LAST_SWEEP.clear()
        LAST_SWEEP["collecting"] = str(config.hydra.sweep.dir)  # until collect() says what it collected
        try:
            self.lock = acquire(Path(config.hydra.sweep.dir), "sweep folder")
        except LockedError as e:  # SystemExit passes Hydra's callback guard: nothing of this sweep runs
            print(f"dribble: error: {e}", file=sys.stderr)
            raise SystemExit(1) from None
        except OSError as e:  # a folder it cannot make or lock: no sweep runs unlocked
            print(f"dribble: error: hydra.sweep.dir={str(config.hydra.sweep.dir)!r}: expected a folder this process can "
                  f"create and lock ({e.strerror or type(e).__name__}: {e.filename or config.hydra.sweep.dir})",
                  file=sys.stderr)
            raise SystemExit(1) from None

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from .locks import release

        try:
            summary = collect(Path(config.hydra.sweep.dir), figures=bool(config.get("figures", True)), into=LAST_SWEEP,
                              csv=bool(OmegaConf.select(config, "collect.csv", default=False)))
            LAST_SWEEP.update(summary)
        except Exception as e:
            LAST_SWEEP["error"] = f"collecting {config.hydra.sweep.dir} failed: {describe_error(e)}"
            log.error("%s", LAST_SWEEP["error"])
        finally:
            release(self.lock)
            self.lock = None


def check_collected(state: dict[str, Any]) -> None:
    """A sweep whose collection never ran to its first write (its callback raised before, which Hydra only
    warns about) gets an error in ``state``, so the command does not end 0 without its tables."""
    if state.get("collecting") and not state.get("error") and "sweep_dir" not in state:
        state["error"] = (f"the sweep in {state['collecting']} was not collected (see the warning above); its jobs' "
                          f"results stand: dribble-collect {state['collecting']}")


def describe_error(e: BaseException) -> str:
    """One line for a collection error; an OSError names its file (``dribble.results`` sees to it)."""
    if isinstance(e, (CollectError, ResultFileError)):
        return str(e)
    if isinstance(e, OSError):
        return f"{e.strerror or type(e).__name__}: {e.filename}" if e.filename else f"{type(e).__name__}: {e}"
    from .config import summarize

    return f"{type(e).__name__}: {summarize(e)}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dribble-collect", description=__doc__.splitlines()[0])
    parser.add_argument("sweep_dir", type=Path, help="a sweep folder (outputs/multirun/NAME/DATE)")
    parser.add_argument("--no-figures", action="store_true", help="tables only")
    parser.add_argument("--csv", action="store_true", help="also episodes.csv, the collected table as text (as collect.csv=true)")
    args = parser.parse_args(argv)
    if not args.sweep_dir.is_dir():
        print(f"dribble-collect: error: {args.sweep_dir} is not a folder", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from .locks import LockedError, locked

    try:
        check_sweep_dir(args.sweep_dir)  # before its lock file is made in it
        with locked(args.sweep_dir, "sweep folder"):  # a running sweep holds it until its own collection is written
            summary = collect(args.sweep_dir, figures=not args.no_figures, csv=args.csv)
    except LockedError as e:
        print(f"dribble-collect: error: {e}", file=sys.stderr)
        return 1
    except Exception as e:
        print(f"dribble-collect: error: {describe_error(e)}", file=sys.stderr)
        return 1
    print(f"{summary['ok']}/{summary['jobs']} jobs collected into {args.sweep_dir / 'episodes.parquet'}")
    for f in summary["failed"]:
        print(f"  failed or unfinished: {f}", file=sys.stderr)
    return 1 if summary["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
