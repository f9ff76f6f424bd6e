"""Problem kind 'study': many solves of a base problem of any kind, on Dask, surviving interruption.

``kneeopt solve STUDY --out DIR [--workers N | --scheduler ADDRESS]`` reads the study (:mod:`.spec`),
makes its tasks (:mod:`.tasks`), runs those the task store ``DIR/tasks`` has not recorded
(:mod:`.runner`, :mod:`.store`), and summarises every recorded task (:mod:`.analysis`) into
``result.json`` (status, task counts, where tasks ran, the summary) and CSV tables; the figures are
views (:mod:`kneeopt.viz.study_figures`). ``--workers 0`` runs serially in one process.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

from ...files import OutputFolder, atomic_write_json, atomic_write_text
from ..registry import LoadedProblem, ProblemFileError, ProblemKind, Progress, RunReport, Table, register_kind
from .analysis import SUMMARIES, Json, Row
from .runner import RunStats, run_tasks
from .spec import Execution, StudySpec, load_study_table
from .store import TaskStore, TaskTable
from .tasks import make_tasks

CSV_NAMES = {"sweep": "sobol.csv", "recovery": "recovery.csv", "bootstrap": "insertions_ci.csv", "solve": "tasks.csv"}


@dataclass
class StudyResult:
    """A run of a study: the spec, this run's :class:`~.runner.RunStats`, the task table (every recorded
    task, by id), and the summary (JSON-ready)."""

    spec: StudySpec
    stats: RunStats
    table: TaskTable
    summary: Json
    status: str
    rows: list[Row]


def with_execution(lp: LoadedProblem, workers: int | None = None, scheduler: str | None = None) -> LoadedProblem:
    """The loaded study with where its tasks run (``--workers``, ``--scheduler``)."""
    if not isinstance(lp.spec, StudySpec):
        raise ProblemFileError(f"{lp.source}: kind '{lp.kind.name}' is not 'study'")
    lp.spec.execution = Execution(workers, scheduler)
    return lp


def first_error(table: TaskTable) -> str:
    """``' (the first: ERROR)'`` of a task table's first failed task, or '' (none recorded)."""
    errors = [e for e in table.get("error", []) if e] if table else []
    return f" (the first: {errors[0]})" if errors else ""


def run_study(spec: StudySpec, out_dir: Path, progress: bool = True) -> StudyResult:
    tasks = make_tasks(spec)
    store = TaskStore(OutputFolder.folder_of(out_dir), spec.name, spec.fingerprint, spec.batch)
    stats = run_tasks(spec, tasks, store, progress=progress)
    table = store.read()
    ids = table.get("task_id")
    if ids is not None and len(set(ids.tolist())) != len(ids):
        from ...errors import DataError

        raise DataError(f"{store.path}: a task is recorded twice; the store is damaged")
    done = int((table["outcome"] == "done").sum()) if table else 0
    # a summary needs a done task's columns; the table of a grid's solves lists failed tasks too
    summary, rows = SUMMARIES[spec.task](spec, table) if table and (done or spec.task == "solve") else ({}, [])
    status = "solved" if done and len(table["task_id"]) == len(tasks) else (
        f"{done} of {len(tasks)} tasks done" if done else f"all {len(tasks)} tasks failed{first_error(table)}")
    return StudyResult(spec, stats, table, summary, status, rows)


def _csv(rows: list[Row]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for r in rows:
        w.writerow([f"{v:.10g}" if isinstance(v, float) else v for v in r])
    return buf.getvalue()


def result_json(res: StudyResult) -> Json:
    spec, st, t = res.spec, res.stats, res.table
    workers_all: dict[str, int] = {}
    for w in (t.get("worker", []) if t else []):
        workers_all[w] = workers_all.get(w, 0) + 1
    failed = [e for e in (t.get("error", []) if t else []) if e]
    return {
        "kind": "study", "name": spec.name, "problem_file": str(spec.source), "status": res.status,
        "base": str(spec.base.source), "base_kind": spec.base.kind.name, "task": spec.task, "seed": spec.seed,
        "design": {"kind": spec.design.kind, "samples": spec.design.samples, "sd_mm": spec.design.sd_mm,
                   "parameters": list(spec.design.parameters), "spread": spec.design.spread,
                   "values": spec.design.values},
        "tasks": {"total": st.total, "recorded": int(len(t["task_id"])) if t else 0,
                  "done": int((t["outcome"] == "done").sum()) if t else 0, "failed": len(failed),
                  "already_recorded_before_this_run": st.already, "ran_this_run": st.ran,
                  "failed_this_run": st.failed, "first_errors": failed[:5]},
        "this_run": {"where": st.where, "workers": st.workers, "wall_time_s": st.wall_s,
                     "tasks_per_s": st.ran / st.wall_s if st.wall_s > 0 else None,
                     "tasks_by_worker": dict(st.by_worker), "largest_chunk": st.largest_chunk},
        "tasks_by_worker_all_runs": workers_all,
        "task_time_s": {"mean": float(t["time_s"].mean()), "max": float(t["time_s"].max())} if t else {},
        "task_store": "tasks/ (Parquet, one file per batch)",
        "summary": res.summary, "notes": spec.notes,
    }


def write_study(res: StudyResult, out_dir: Path) -> list[Path]:
    files = [atomic_write_json(Path(out_dir) / "result.json", result_json(res))]
    if res.rows:
        files.append(atomic_write_text(Path(out_dir) / CSV_NAMES[res.spec.task], _csv(res.rows)))
    return files


def summary_lines(res: StudyResult) -> list[str]:
    st = res.stats
    doc = result_json(res)
    lines = [f"status: {res.status}",
             f"tasks: {doc['tasks']['recorded']}/{st.total} recorded ({doc['tasks']['done']} done, "
             f"{doc['tasks']['failed']} failed); this run: {st.ran} ran ({st.failed} failed), {st.already} already recorded",
             f"ran on: {st.where}; wall time {st.wall_s:.2f} s"
             + (f", {st.ran / st.wall_s:.1f} tasks/s" if st.wall_s > 0 and st.ran else "")
             + (f"; short tasks sent in chunks of up to {st.largest_chunk}" if st.largest_chunk > 1 else "")]
    for w, n in sorted(st.by_worker.items()):
        lines.append(f"  {w}: {n} tasks")
    return lines


class StudyKind(ProblemKind[StudySpec]):
    """'study': a base problem of any kind and its variations, run as tasks on Dask."""

    name = "study"

    def load(self, table: Table, source: Path) -> StudySpec:
        return load_study_table(table, source)

    def run(self, spec: StudySpec, out_dir: Path, progress: Progress | None = None) -> RunReport:
        """Run the study. ``progress`` only switches the study's own bar on (given) or off (None): that bar
        counts tasks and shows the failed ones and the rate, which ``progress(done, total)`` cannot carry, so
        the callback itself is never called."""
        res = run_study(spec, Path(out_dir), progress=progress is not None)
        return RunReport(res.status, write_study(res, Path(out_dir)), summary_lines(res), res)


register_kind(StudyKind())
