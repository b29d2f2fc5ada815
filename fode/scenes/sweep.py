"""Parameter studies (alpha, np, laws, steps) on any :class:`concurrent.futures.Executor`.

``run_sweep(func, tasks)`` calls ``func(**task)`` for every task (a dict of parameters; the
function must be importable at module level so that a process pool can pickle it) and
returns one row per task, ``{**task, **func(**task)}``, in the order of ``tasks``. Where it
runs:

* ``executor=...``: any Executor you made (a Dask client's ``client.get_executor()``, a
  ``ThreadPoolExecutor``...);
* ``scheduler="tcp://host:8786"``: a Dask cluster (``pip install 'fode[dask]'``; the import is
  guarded and a missing ``dask.distributed`` is a clear error);
* otherwise a local :class:`~concurrent.futures.ProcessPoolExecutor` with ``workers``
  processes (default: the CPU count); ``workers=1`` runs in this process.

A tqdm progress bar follows the completed tasks. :func:`write_results` writes the rows as CSV
and JSON side by side (``<stem>.csv``, ``<stem>.json``).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

__all__ = ["run_sweep", "make_executor", "write_results", "add_executor_arguments"]


@contextlib.contextmanager
def make_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[Executor | None]:
    """Yield a Dask executor (``scheduler`` given), a process pool (``workers`` > 1), or None
    (run in this process)."""
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise RuntimeError(
                "a --scheduler needs dask.distributed, which is not installed: "
                "pip install 'fode[dask]' (or 'dask[distributed]')"
            ) from None
        client = Client(scheduler)
        try:
            yield client.get_executor()
        finally:
            client.close()
        return
    if workers is None:
        workers = os.cpu_count() or 1
    if int(workers) < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if int(workers) == 1:
        yield None
        return
    with ProcessPoolExecutor(max_workers=int(workers)) as pool:
        yield pool


def run_sweep(
    func: Callable[..., dict],
    tasks: Sequence[dict],
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    desc: str = "sweep",
) -> list[dict]:
    """Run ``func(**task)`` for every task; return ``[{**task, **result}, ...]`` in task order."""
    tasks = [dict(t) for t in tasks]
    results: list[dict | None] = [None] * len(tasks)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), desc=desc, leave=False)

    def finish(k: int, out: Any) -> None:
        if not isinstance(out, dict):
            raise TypeError(f"the sweep function must return a dict, got {type(out).__name__}")
        results[k] = {**tasks[k], **out}
        if bar is not None:
            bar.update(1)

    try:
        if executor is not None:
            futures = {executor.submit(func, **t): k for k, t in enumerate(tasks)}
            for fut in as_completed(futures):
                finish(futures[fut], fut.result())
        else:
            with make_executor(workers, scheduler) as ex:
                if ex is None:
                    for k, t in enumerate(tasks):
                        finish(k, func(**t))
                else:
                    futures = {ex.submit(func, **t): k for k, t in enumerate(tasks)}
                    for fut in as_completed(futures):
                        finish(futures[fut], fut.result())
    finally:
        if bar is not None:
            bar.close()
    return [r for r in results if r is not None]


def _plain(value: Any) -> Any:
    """JSON-friendly value: numpy scalars to Python, non-finite floats to strings."""
    if hasattr(value, "item") and not isinstance(value, (list, dict, str)):
        try:
            value = value.item()
        except (ValueError, AttributeError):
            pass
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def write_results(
    rows: Sequence[dict], out_dir: str | Path, stem: str, meta: dict | None = None
) -> tuple[Path, Path]:
    """Write ``rows`` to ``out_dir/stem.csv`` (scalar columns) and ``out_dir/stem.json``
    (everything, plus ``meta``); returns both paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = [_plain(dict(r)) for r in rows]
    columns: list[str] = []
    for r in rows:
        for key, val in r.items():
            if key not in columns and not isinstance(val, (list, dict)):
                columns.append(key)
    csv_path = out / f"{stem}.csv"
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    json_path = out / f"{stem}.json"
    json_path.write_text(json.dumps({"meta": _plain(meta or {}), "rows": rows}, indent=1))
    return csv_path, json_path


def add_executor_arguments(parser) -> None:
    """``--workers N`` and ``--scheduler ADDRESS`` for command lines that run sweeps."""
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: CPU count; 1 = in-process)",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Dask scheduler address, e.g. tcp://host:8786 (needs fode[dask])",
    )
