"""Wall-time studies of fode's PECE: its scaling with the step count N, and its speed against
pycaputo's PECE at one N (the README's speed ratio), on ``D^alpha y = -y``, T = 1.

Both run in this process and time best-of-k after an untimed warm-up (see
:func:`fode.studies.work_precision.run_method`); the Markdown of ``fode bench`` is
``fode.reproduce.work_precision``.
"""

from __future__ import annotations

import math
import time

__all__ = ["scaling", "speed_ratio"]


def scaling(
    log2n_low: int = 14,
    log2n_high: int = 20,
    alpha: float = 0.5,
    *,
    repeats: int = 3,
    min_seconds: float = 1.0,
) -> list[dict]:
    """Wall time of fode's PECE on ``D^alpha y = -y`` (T = 1) for N = 2^low ... 2^high (best of up
    to ``repeats`` runs while they total under ``min_seconds``), with
    ``time / (N log2 N)`` and the local exponent ``log2(t_2N / t_N)`` (1 for O(N), 2 for O(N^2))."""
    from fode.studies.work_precision import powers_of_two, run_method
    from fode.verification.exact import relaxation

    problem = relaxation(alpha)
    run_method(problem, "pece", 256, repeats=1)  # untimed warm-up
    out: list[dict] = []
    for n in powers_of_two(log2n_low, log2n_high):
        row = run_method(problem, "pece", n, repeats=repeats, min_seconds=min_seconds)
        entry = {
            "N": n,
            "seconds": row.seconds,
            "error": row.error,
            "us_per_N_log2N": 1e6 * row.seconds / (n * math.log2(n)),
            "local_exponent": None,
        }
        if out:
            entry["local_exponent"] = math.log2(row.seconds / out[-1]["seconds"])
        out.append(entry)
    return out


def speed_ratio(log2n: int = 15, alpha: float = 0.5) -> dict:
    """fode's PECE against pycaputo's PECE on ``D^alpha y = -y`` (T = 1) at N = 2^log2n, in this
    process: fode best of 3 after an untimed warm-up, pycaputo once (it is O(N^2)); wall and CPU
    time (CPU time of this process is less disturbed by other jobs on a shared machine)."""
    from fode.studies.peers import pycaputo_available
    from fode.studies.work_precision import run_method
    from fode.verification.exact import relaxation

    problem = relaxation(alpha)
    n = 2**log2n

    def timed(method: str, runs: int) -> tuple[float, float, float]:
        """(best wall seconds, best CPU seconds of this process, error at T) over ``runs`` runs."""
        run_method(problem, method, 256, repeats=1)  # untimed warm-up
        wall, cpu, error = math.inf, math.inf, math.nan
        for _ in range(runs):
            c0 = time.process_time()
            row = run_method(problem, method, n, repeats=1)
            cpu = min(cpu, time.process_time() - c0)
            wall, error = min(wall, row.seconds), row.error
        return wall, cpu, error

    fode_wall, fode_cpu, fode_error = timed("pece", 3)
    out = {
        "problem": problem.name,
        "N": n,
        "fode_seconds": fode_wall,
        "fode_cpu_seconds": fode_cpu,
        "fode_error": fode_error,
        "peer_seconds": None,
        "peer_cpu_seconds": None,
        "peer_error": None,
        "ratio": None,
        "cpu_ratio": None,
    }
    if pycaputo_available():
        peer_wall, peer_cpu, peer_error = timed("pycaputo-pece", 1)
        out.update(
            peer_seconds=peer_wall,
            peer_cpu_seconds=peer_cpu,
            peer_error=peer_error,
            ratio=peer_wall / fode_wall,
            cpu_ratio=peer_cpu / fode_cpu,
        )
    return out
