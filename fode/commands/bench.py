"""``fode bench``: work-precision table of every solver method, and pycaputo where installed.

Problems: ``D^a y = -y`` (a = 0.3, 0.5, 0.8; exact ``E_a(-t^a)`` from mpmath) and the
Diethelm-Ford-Freed problem (a = 0.5), T = 1, N = 2^6 ... 2^K (K = 16; quick: 10). Error: at T.
pycaputo's PECE and Trapezoidal run on the same problems in the same process (they are O(N^2),
so only up to N = 2^``--peer-max-log2n``). Full mode adds fode's PECE against pycaputo's PECE on
``D^0.5 y = -y`` at N = 2^15 and the scaling of fode's PECE from 2^14 to 2^20 steps.
Unless ``--no-adaptive``: adaptive (rtol/atol) runs beside uniform ones with both norms (error at T
and max-norm over the run's own grid) and the tolerance-proportionality table against exact
solutions (quick: ``D^0.5 y = -y``, rtol 1e-3..1e-5; full: the exact catalogue, rtol 1e-3..1e-7).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

HELP = "work-precision table of every solver method (and pycaputo where installed)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--quick", action="store_true", help="N up to 2^10, peers up to 2^8, no scaling table"
    )
    parser.add_argument(
        "--max-log2n",
        type=int,
        default=None,
        metavar="K",
        help="largest N = 2^K for fode's methods (default 16; quick: 10)",
    )
    parser.add_argument(
        "--peer-max-log2n",
        type=int,
        default=None,
        metavar="K",
        help="largest N = 2^K for pycaputo (default 12; quick: 8)",
    )
    parser.add_argument("--no-peers", action="store_true", help="skip pycaputo even where installed")
    parser.add_argument(
        "--no-adaptive",
        action="store_true",
        help="skip the adaptive (rtol/atol) runs and the tolerance-proportionality table",
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON instead of tables")
    parser.add_argument(
        "--out", default=None, metavar="DIR", help="also write CSV, JSON and a work-precision PNG into DIR"
    )


#: the files ``fode bench --out DIR`` writes (``--json`` adds bench_full.json; without
#: --no-adaptive also work_precision_adaptive.csv/.png); bench.manifest.json comes last
EXPECTED = ("bench.csv", "bench.json", "bench.png")


def run(args: argparse.Namespace) -> int:
    from fode.outputs import announce, check_output_dir, output_set, sigterm_as_sigint

    try:  # every flag is checked before any output is begun (a bad value leaves no manifest)
        _check_flags(args)
        out = check_output_dir(args.out, "--out") if args.out is not None else None
    except ValueError as exc:
        print(f"fode bench: error: {exc}", file=sys.stderr)
        return 2
    try:
        with sigterm_as_sigint(), output_set(out, "bench", EXPECTED) as outputs:
            status = _bench(args, out, outputs)
    except KeyboardInterrupt:
        print("fode bench: interrupted" + (f"; {out} is marked partial" if out else ""), file=sys.stderr)
        return 130
    if outputs is not None:
        announce("fode bench", [*outputs.files, outputs.manifest], args.json)
    return status


#: allowed ranges of --max-log2n and --peer-max-log2n
MAX_LOG2N = (1, 22)
PEER_MAX_LOG2N = (1, 16)


def _check_flags(args: argparse.Namespace) -> None:
    """ValueError naming the flag when --max-log2n or --peer-max-log2n is out of its range."""
    for flag, value, (lo, hi) in (
        ("--max-log2n", args.max_log2n, MAX_LOG2N),
        ("--peer-max-log2n", args.peer_max_log2n, PEER_MAX_LOG2N),
    ):
        if value is not None and not lo <= value <= hi:
            raise ValueError(f"{flag} must be an integer in [{lo}, {hi}], got {value}")


def _bench(args: argparse.Namespace, out: Path | None, outputs) -> int:
    from fode.outputs import write_json
    from fode.reproduce.work_precision import (
        adaptive_section,
        ratios_markdown,
        scaling_markdown,
        speed_ratio_markdown,
        tables_markdown,
    )
    from fode.studies.peers import PEER_METHODS, pycaputo_available
    from fode.studies.speed import scaling, speed_ratio
    from fode.studies.work_precision import (
        FODE_METHODS,
        NORM_TEXT,
        benchmark_problems,
        measure_work_precision,
        plot_work_precision,
        powers_of_two,
        ratios_equal_error,
        ratios_equal_n,
        write_rows,
    )

    max_k = args.max_log2n if args.max_log2n is not None else (10 if args.quick else 16)
    peer_k = args.peer_max_log2n if args.peer_max_log2n is not None else (8 if args.quick else 12)
    low = 6
    low = min(low, max_k)
    problems = benchmark_problems()
    methods = list(FODE_METHODS)
    steps = {m: powers_of_two(low, max_k) for m in methods}
    peers = (not args.no_peers) and pycaputo_available()
    if peers:
        for m in PEER_METHODS:
            methods.append(m)
            steps[m] = powers_of_two(min(low, peer_k), min(peer_k, max_k))

    def progress(row) -> None:
        if not args.json:
            print(
                f"  {row.problem:12s} {row.method:14s} N={row.N:<7d} error={row.error:.2e} "
                f"{row.seconds:.3g} s",
                file=sys.stderr,
                flush=True,
            )

    start = time.perf_counter()
    not_written: list[str] = []  # files that could not be written (a full disk...)
    rows = measure_work_precision(problems, methods, steps, progress=progress)
    adaptive_md = None
    if not args.no_adaptive:

        def adaptive_progress(row) -> None:
            if not args.json:
                kind = f"N={row.N}" if row.rtol is None else f"rtol={row.rtol:.0e} steps={row.N}"
                print(
                    f"  {row.problem:12s} {row.method:8s} {kind:24s} max-norm={row.error_max:.2e} "
                    f"{row.seconds:.3g} s",
                    file=sys.stderr,
                    flush=True,
                )

        try:
            adaptive_md = adaptive_section(out, args.quick, progress=adaptive_progress)
        except OSError as exc:
            not_written.append(f"the adaptive section's files ({exc})")
    scale = None if args.quick else scaling()
    head = None if (args.quick or not peers) else speed_ratio()
    total = time.perf_counter() - start

    if out is not None:
        try:
            write_rows(rows, out, "bench")
            plot_work_precision(rows, out / "bench.png", {p.name: p.description for p in problems})
        except OSError as exc:
            not_written.append(f"bench.csv/json/png ({exc})")

    if args.json:
        payload = {
            "norm": NORM_TEXT,
            "rows": [asdict(r) for r in rows],
            "ratios_equal_n": ratios_equal_n(rows),
            "ratios_equal_error": ratios_equal_error(rows, list(PEER_METHODS)) if peers else [],
            "scaling": scale,
            "headline": head,
            "pycaputo": peers,
            "adaptive_markdown": adaptive_md,
            "seconds": total,
        }
        if out is not None:
            try:
                write_json(out / "bench_full.json", payload, indent=1)
            except OSError as exc:
                not_written.append(f"bench_full.json ({exc})")
        print(json.dumps(payload, indent=1))
        return _not_written(not_written, outputs)

    print(f"# fode bench ({'quick' if args.quick else 'full'}): N = 2^{low} ... 2^{max_k}")
    print()
    print(f"Norm: {NORM_TEXT}. Wall time: best of up to 5 runs for runs under 0.2 s.")
    print()
    print(tables_markdown(rows, problems))
    print()
    if peers:
        print(
            f"Peer: pycaputo PECE and Trapezoidal, same problems and grids, N up to 2^{min(peer_k, max_k)}."
        )
        print()
        print(ratios_markdown(rows))
    elif args.no_peers:
        print("Peers skipped (--no-peers).")
    else:
        print("pycaputo is not installed (optional `bench` extra): no peer comparison.")
    if adaptive_md is not None:
        print()
        print(adaptive_md)
    if head is not None:
        print()
        print(speed_ratio_markdown(head))
    if scale is not None:
        print()
        print(scaling_markdown(scale))
    print()
    print(f"Total time: {total:.1f} s.")
    return _not_written(not_written, outputs)


def _not_written(not_written: list[str], outputs) -> int:
    """0, or 1 with the files that were not written named (and the manifest marked so)."""
    if not not_written:
        return 0
    print(f"fode bench: error: not written: {'; '.join(not_written)}", file=sys.stderr)
    if outputs is not None:
        outputs.finish(False, "write-failed", "not written: " + "; ".join(not_written))
    return 1
