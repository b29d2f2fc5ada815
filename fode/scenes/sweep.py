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

Every point can be validated before any is run (``validate=``); with ``on_error="record"`` a
failed point becomes a row with its ``error`` while the others are kept; a process pool whose
worker dies is rebuilt once for the unfinished points. A tqdm progress bar follows the
completed tasks (by default only when stderr is a terminal). :func:`write_results` writes the
rows as CSV and JSON side by side (``<stem>.csv``, ``<stem>.json``), each file atomically.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from fode.outputs import atomic_write, write_json

__all__ = [
    "run_sweep",
    "validate_points",
    "make_executor",
    "check_scheduler",
    "SchedulerUnreachable",
    "SweepInterrupted",
    "write_results",
    "add_executor_arguments",
]


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM where the command maps it so) during a sweep; ``rows`` holds the
    points finished so far (task order) and, with ``on_error="record"``, the unfinished ones
    with ``error = "not run: interrupted"``."""

    def __init__(self, rows: list[dict]) -> None:
        super().__init__("sweep interrupted")
        self.rows = rows


class SchedulerUnreachable(RuntimeError):
    """A ``--scheduler`` address where no Dask scheduler answers."""


#: seconds to wait for a Dask scheduler to answer before :class:`SchedulerUnreachable`
SCHEDULER_TIMEOUT = 5.0


def check_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT) -> None:
    """Fail fast when nothing listens at a ``tcp://host:port`` scheduler address (one TCP
    connection attempt of at most ``timeout`` seconds); other address forms are left to Dask."""
    import socket
    from urllib.parse import urlsplit

    if not isinstance(address, str) or not address.strip():
        raise ValueError(f"--scheduler must be an address such as tcp://host:8786, got {address!r}")
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme not in ("tcp", "tls"):
        return
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        raise ValueError(f"--scheduler {address!r}: the port must be a number (tcp://host:8786)") from None
    if not host or port is None:
        raise ValueError(f"--scheduler {address!r} needs a host and a port, e.g. tcp://host:8786")
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        if isinstance(exc, TimeoutError):
            why = f"no answer within {timeout:g} s: timed out"
        else:
            why = exc.strerror or str(exc) or type(exc).__name__
        raise SchedulerUnreachable(
            f"cannot reach the Dask scheduler at {address} ({why}); start one "
            "(dask scheduler) or check the address, or drop --scheduler to run locally"
        ) from None


@contextlib.contextmanager
def make_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[Executor | None]:
    """Yield a Dask executor (``scheduler`` given), a process pool (``workers`` > 1), or None
    (run in this process). An unreachable ``tcp://`` scheduler raises
    :class:`SchedulerUnreachable` within :data:`SCHEDULER_TIMEOUT` seconds."""
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise RuntimeError(
                "a --scheduler needs dask.distributed, which is not installed: "
                "pip install 'fode[dask]' (or 'dask[distributed]')"
            ) from None
        check_scheduler(scheduler)
        try:
            client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT}s")
        except OSError as exc:
            raise SchedulerUnreachable(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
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
    pool = ProcessPoolExecutor(max_workers=int(workers))
    try:
        yield pool
    except BaseException:
        # queued points are not started and running ones are stopped (a Ctrl-C reaches the
        # workers too, a SIGTERM only this process); no public API ends the workers, hence
        # the executor's process table
        running = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in running:
            with contextlib.suppress(Exception):
                proc.kill()
        raise
    pool.shutdown()


def _reason(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def validate_points(validate: Callable[..., Any], tasks: Sequence[dict]) -> None:
    """Call ``validate(**task)`` for every task before any is run; one ``ValueError`` lists
    every bad point (its index, parameters and reason)."""
    bad = []
    for k, t in enumerate(tasks):
        try:
            validate(**t)
        except (ValueError, TypeError, ArithmeticError) as exc:
            shown = ", ".join(f"{key}={val!r}" for key, val in t.items() if not isinstance(val, dict))
            bad.append(f"point {k} ({shown}): {exc}")
    if bad:
        raise ValueError(
            f"{len(bad)} of {len(tasks)} sweep points are invalid (nothing was run): " + "; ".join(bad)
        )


def run_sweep(
    func: Callable[..., dict],
    tasks: Sequence[dict],
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool | None = None,
    desc: str = "sweep",
    validate: Callable[..., Any] | None = None,
    on_error: str = "raise",
) -> list[dict]:
    """Run ``func(**task)`` for every task; return ``[{**task, **result}, ...]`` in task order.

    ``validate(**task)``, when given, checks every task before any is run (see
    :func:`validate_points`). ``on_error="raise"`` stops at the first failed point;
    ``"record"`` keeps going and gives a failed point the row ``{**task, "error": "Type:
    reason"}``. A local process pool whose worker dies (killed, out of memory) is rebuilt and
    the unfinished points are run once more; a point whose worker dies again fails with that
    reason. Ctrl-C raises :class:`SweepInterrupted` holding the rows finished so far.
    ``progress=None`` shows a bar only when stderr is a terminal.
    """
    if on_error not in ("raise", "record"):
        raise ValueError(f"on_error must be 'raise' or 'record', got {on_error!r}")
    tasks = [dict(t) for t in tasks]
    if validate is not None:
        validate_points(validate, tasks)
    results: list[dict | None] = [None] * len(tasks)
    if progress is None:
        progress = bool(getattr(sys.stderr, "isatty", lambda: False)())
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

    def failed(k: int, exc: BaseException) -> None:
        if on_error == "raise":
            raise exc
        results[k] = {**tasks[k], "error": _reason(exc)}
        if bar is not None:
            bar.update(1)

    def collect(futures: dict, broken: list[int]) -> None:
        for fut in as_completed(futures):
            k = futures[fut]
            try:
                out = fut.result()
            except BrokenProcessPool:
                broken.append(k)
                continue
            except Exception as exc:  # noqa: BLE001 - one point's failure, kept with its reason
                failed(k, exc)
                continue
            finish(k, out)

    try:
        if executor is not None:
            broken: list[int] = []
            collect({executor.submit(func, **t): k for k, t in enumerate(tasks)}, broken)
            for k in broken:
                failed(k, BrokenProcessPool("the executor's worker process died"))
        else:
            pending = list(range(len(tasks)))
            for attempt in (1, 2):
                broken = []  # points whose worker process died
                with make_executor(workers, scheduler) as ex:
                    if ex is None:
                        for k in pending:
                            try:
                                out = func(**tasks[k])
                            except Exception as exc:  # noqa: BLE001
                                failed(k, exc)
                                continue
                            finish(k, out)
                    else:
                        collect({ex.submit(func, **tasks[k]): k for k in pending}, broken)
                if not broken:
                    break
                pending = sorted(broken)
                if attempt == 2:
                    for k in pending:
                        failed(
                            k,
                            BrokenProcessPool(
                                "the worker process running this point died twice (killed, or out of memory?)"
                            ),
                        )
    except KeyboardInterrupt:
        if on_error == "record":
            for k, r in enumerate(results):
                if r is None:
                    results[k] = {**tasks[k], "error": "not run: interrupted"}
        raise SweepInterrupted([r for r in results if r is not None]) from None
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
    with atomic_write(csv_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    json_path = write_json(out / f"{stem}.json", {"meta": _plain(meta or {}), "rows": rows}, indent=1)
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
