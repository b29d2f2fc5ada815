"""Seeded fuzzing of ``fode`` command-line flags: one bad flag or value per call, counted.

    python benchmarks/fuzz_cli.py [--seed 20] [--n 0] [--timeout 20] [--show 0] [--only run,rebound]

Every case is one valid ``fode`` command line (``run`` on a shipped scene, ``rebound`` with a
linear law, ``convergence`` on ``examples/my_problem.py``, ``verify``, ``bench``, ``report``)
with one defect: a flag's value of the wrong type (a word, ``true``, an empty string), out of
range (0, negative, nan, inf, huge), an unknown choice, a missing or unwritable path, or an
unknown flag. Every defect of every command is listed in :data:`DEFECTS`; ``--n`` of them are
drawn with ``random.Random(seed)`` (all with ``--n 0``). Slow commands (``verify``, ``bench``,
``report``) get only defects that should be refused before any work.

Each case runs as its own subprocess (``python -m fode.cli ...`` in a fresh temporary folder,
``--out`` there) under a wall-clock ``--timeout``, and is counted as:

* ``named error``: exit status 2 with a ``fode ...: error:`` (or argparse ``error:``) line that
  names the flag (its spelling, or its destination name);
* ``vague error``: exit status 2 whose message does not name the flag;
* ``traceback``: ``Traceback (most recent call last)`` in the output, or an exit status other
  than 0, 1, 2;
* ``hang``: still running after ``--timeout`` seconds (the bad value accepted, then a long run);
* ``silent``: exit status 0 (the defect accepted);
* ``failed run``: exit status 1 (accepted, then the work failed).

``--show N`` prints N cases of each outcome but ``named error``.
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = str(ROOT / "fode" / "scenes" / "data" / "fig3_stack.toml")
PROBLEM = str(ROOT / "examples" / "my_problem.py")

#: the valid command line of each command (fast enough that a silent acceptance ends in time)
BASE = {
    "run": ["run", SCENE, "--t-end", "0.002", "--no-progress"],
    "rebound": [
        "rebound",
        "--law",
        "linear",
        "--k",
        "5000",
        "--c",
        "0.4",
        "--mass",
        "0.0042",
        "--velocity",
        "0.2",
        "--steps",
        "200",
    ],
    "convergence": [
        "convergence",
        f"{PROBLEM}:problem",
        "--methods",
        "pece",
        "--n-min",
        "16",
        "--n-max",
        "64",
    ],
    "verify": ["verify", "--quick"],
    "bench": ["bench", "--quick", "--no-peers", "--no-adaptive"],
    "report": ["report", "--quick"],
}

BAD_NUMBERS = ["abc", "", "true", "nan", "inf", "-inf", "0", "-1", "1e400", "1e-400", "0x10"]
BAD_INTS = ["abc", "", "2.5", "0", "-1", "nan", "1e9", "10**6", "99999999999999999999"]

#: (command, flag named in the message, argument list replacing/adding to the base)
DEFECTS: list[tuple[str, str, list[str]]] = []


def add(cmd: str, flag: str, *args: str) -> None:
    DEFECTS.append((cmd, flag, list(args)))


for v in BAD_NUMBERS:
    add("run", "--t-end", "--t-end", v)
    add("run", "--h", "--h", v)
    add("run", "--rtol", "--rtol", v)
    if v not in ("0", "1e-400"):  # (atol = 0 with rtol > 0 is pure relative control: valid)
        add("run", "--atol", "--rtol", "1e-3", "--atol", v)
for v in ["2", "1e-300", "1", "-0.1"]:
    add("run", "--rtol", "--rtol", v)
add("run", "--atol", "--atol", "1e-6")  # --atol without --rtol
add("run", "--h", "--h", "1e-4", "--rtol", "1e-3")  # both
add("run", "--h", "--h", "1e-12")  # work estimate
add("run", "--t-end", "--t-end", "1e300")
for v in [
    "",
    "alpha",
    "alpha=",
    "alpha=abc",
    "alpha=1.5",
    "alpha=-0.1",
    "beta=0.1",
    "alpha=0.1,,0.2",
    "alpha=nan",
    "alpha=0.1:0.5",
]:
    add("run", "--sweep", "--sweep", v)
for v in ["0", "-1", "abc", "2.5", "10**9"]:
    add("run", "--workers", "--sweep", "alpha=0.1,0.2", "--workers", v)
add("run", "--scheduler", "--sweep", "alpha=0.1", "--scheduler", "tcp://127.0.0.1:1")
add("run", "--scheduler", "--scheduler", "tcp://127.0.0.1:1")  # without --sweep
add("run", "--out", "--out", "")
add("run", "--out", "--out", "/proc/fode-no-such-dir/x")
add("run", "--out", "--out", "FILE")  # an existing file
add("run", "--plot", "--plot", "/proc/fode-no-such-dir/x.png")
add("run", "--plot", "--plot", "")
add("run", "--plot", "--plot", "x.txt")
add("run", "FILE", "SCENE=/nonexistent.toml")
add("run", "FILE", "SCENE=")
add("run", "FILE", "SCENE=FILE")  # not TOML
add("run", "--bogus", "--bogus")
add("run", "--h", "--keys", "--h", "abc")

REBOUND_VALUES = {
    "--k": BAD_NUMBERS,  # (k = 1e300 is resolved: rebound works in overlap coordinates)
    "--c": [v for v in BAD_NUMBERS if v not in ("0", "1e-400")] + ["1e300"],  # (c = 0: no damping)
    "--mass": BAD_NUMBERS + ["1e-300"],
    "--velocity": BAD_NUMBERS + ["1e300"],
    "--gravity": ["abc", "nan", "inf", "-1", "1e300"],
    "--steps": BAD_INTS,
    "--rtol": ["abc", "2", "0", "-1", "1e-300", "nan"],
    "--atol": ["abc", "-1", "nan", "inf"],
}
for flag, values in REBOUND_VALUES.items():
    for v in values:
        extra = ["--rtol", "1e-4"] if flag == "--atol" else []
        add("rebound", flag, *extra, flag, v)
for v in ["abc", "-0.1", "1.5", "nan"]:
    add("rebound", "--alpha", "--law", "fractional", "--alpha", v)
add("rebound", "--alpha", "--alpha", "0.5")  # linear law with --alpha
add("rebound", "--k-unload", "--k-unload", "1e4")  # linear law with --k-unload
for v in ["abc", "-1", "10", "nan"]:
    add("rebound", "--k-unload", "--law", "walton-braun", "--k-unload", v)
add("rebound", "--law", "--law", "hertz")
add("rebound", "--release", "--release", "never")
for v in ["rk45", "", "PECE"]:
    add("rebound", "--method", "--method", v)
for v in [
    "",
    "mass",
    "mass=1:2",
    "mass=0:1:3",
    "mass=1:2:0",
    "mass=1:2:abc",
    "mass=1:2:2.5",
    "speed=1:2:3",
    "velocity=-1:1:3",
    "mass=1:2:1e9",
    "alpha=0:2:3",
]:
    add("rebound", "--sweep", "--sweep", v)
add("rebound", "--plot", "--plot", "/proc/fode-no-such-dir/x.png")
add("rebound", "--plot", "--plot", "")
add("rebound", "--bogus", "--bogus", "1")

CONV_VALUES = {
    "--methods": ["", "rk45", "pece,,pi-rect", "PECE"],
    "--n-min": BAD_INTS + ["128"],  # (128 > --n-max 64)
    "--n-max": BAD_INTS,
    "--n-steps": ["", "abc", "16,abc", "0,16", "-16,32", "16", "32,16", "16,16", "1e9,2e9"],
    "--reference": ["", "magic", "exact,,successive"],
    "--norm": ["l2"],
    "--component": ["abc", "-3", "5", "2.5"],  # (-1: the last component, as in numpy)
    "--reference-n": BAD_INTS,
}
for flag, values in CONV_VALUES.items():
    for v in values:
        if flag == "--reference-n":
            add("convergence", flag, "--reference", "finest", flag, v)
        else:
            add("convergence", flag, flag, v)
add("convergence", "FILE.py:FUNCTION", "PROBLEM=/nonexistent.py:problem")
add("convergence", "FILE.py:FUNCTION", f"PROBLEM={PROBLEM}:nosuch")
add("convergence", "FILE.py:FUNCTION", "PROBLEM=")
add("convergence", "--out", "--out", "")
add("convergence", "--out", "--out", "FILE")
add("convergence", "--out", "--out", "/proc/fode-no-such-dir/x")

for cmd in ("verify", "bench", "report"):
    add(cmd, "--out", "--out", "")
    add(cmd, "--out", "--out", "FILE")
    add(cmd, "--out", "--out", "/proc/fode-no-such-dir/x")
    add(cmd, "--bogus", "--bogus")
add("verify", "--quick", "--quick=1")
for v in ["abc", "", "0", "-1", "2.5", "40", "99999999999999999999", "nan"]:
    add("bench", "--max-log2n", "--max-log2n", v)
    add("bench", "--peer-max-log2n", "--peer-max-log2n", v)
for v in ["", "nosuchsection"]:
    add("report", "--only", "--only", v)


def command_line(cmd: str, args: list[str], tmp: Path) -> list[str]:
    """The base line of ``cmd`` with the defect's arguments (``SCENE=``/``PROBLEM=`` replace the
    positional argument; ``FILE`` is an existing plain file; ``--out`` goes into ``tmp``)."""
    line = list(BASE[cmd])
    plain = tmp / "plain.txt"
    plain.write_text("not a folder, not TOML\n")
    extra: list[str] = []
    for a in args:
        if a.startswith(("SCENE=", "PROBLEM=")):
            v = a.split("=", 1)[1]
            line[1] = str(plain) if v == "FILE" else v
            continue
        extra.append(str(plain) if a == "FILE" else a)
    # a flag in the defect replaces the base's value of it
    for i, a in enumerate(extra):
        if a in line and a.startswith("--") and i + 1 < len(extra) and not extra[i + 1].startswith("--"):
            j = line.index(a)
            del line[j : j + 2]
    if "--out" not in extra and cmd in ("run", "convergence", "verify", "bench", "report"):
        extra += ["--out", str(tmp / "out")]
    if cmd == "run" and "--law" in extra:  # (no --law for run)
        extra.remove("--law")
    if cmd == "rebound" and "--law" in extra and extra[extra.index("--law") + 1] == "walton-braun":
        j = line.index("--c")  # (no damping for the hysteretic law)
        del line[j : j + 2]
    return [sys.executable, "-m", "fode.cli", *line, *extra]


def run_case(cmd: str, flag: str, args: list[str], timeout: float) -> tuple[str, str]:
    with tempfile.TemporaryDirectory() as tmp:
        argv = command_line(cmd, args, Path(tmp))
        try:
            proc = subprocess.run(
                argv, cwd=tmp, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
            )
        except subprocess.TimeoutExpired:
            return "hang", f"still running after {timeout:g} s"
    text = proc.stdout + proc.stderr
    if "Traceback (most recent call last)" in text or proc.returncode not in (0, 1, 2):
        tail = text.strip().splitlines()[-1:] or [""]
        return "traceback", f"exit status {proc.returncode}: {tail[0][:240]}"
    if proc.returncode == 0:
        return "silent", (proc.stdout.strip().splitlines() or [""])[0][:240]
    if proc.returncode == 1:
        return "failed run", (text.strip().splitlines() or [""])[-1][:240]
    msg = next((ln for ln in proc.stderr.splitlines() if "error:" in ln), proc.stderr.strip()[-240:])
    names = [flag, flag.lstrip("-"), flag.lstrip("-").replace("-", "_")]
    if flag == "FILE":
        names += ["scene", "file", "FILE", "plain.txt", ".toml"]
    if flag == "FILE.py:FUNCTION":
        names += ["FUNCTION", "file", "problem", "function", "module"]
    if flag == "--bogus":
        names += ["unrecognized"]
    return ("named error" if any(n in msg for n in names) else "vague error"), msg[:240]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--n", type=int, default=0, help="defects drawn (0: all)")
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds before a call counts as a hang")
    ap.add_argument("--only", default="", help="comma-separated commands to fuzz (default: all)")
    ap.add_argument("--show", type=int, default=0, help="print N cases of each outcome but named error")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    cases = list(DEFECTS)
    if args.only:
        cases = [c for c in cases if c[0] in args.only.split(",")]
    if args.n and args.n < len(cases):
        cases = rng.sample(cases, args.n)
    print(
        f"load average {os.getloadavg()[0]:.2f}; seed {args.seed}; {len(cases)} bad fode command lines "
        f"(of {len(DEFECTS)} defects)"
    )
    counts: Counter = Counter()
    per_cmd: dict[str, Counter] = {}
    examples: dict[str, list[str]] = {}
    start = time.perf_counter()
    for cmd, flag, extra in cases:
        outcome, msg = run_case(cmd, flag, extra, args.timeout)
        counts[outcome] += 1
        per_cmd.setdefault(cmd, Counter())[outcome] += 1
        examples.setdefault(outcome, []).append(f"  fode {cmd} {' '.join(extra)}\n      -> {msg}")
    outcomes = ("named error", "vague error", "traceback", "hang", "silent", "failed run")
    print(f"{'command':<12}" + "".join(f"{o:>13}" for o in outcomes))
    for cmd in BASE:
        if cmd in per_cmd:
            print(f"{cmd:<12}" + "".join(f"{per_cmd[cmd][o]:>13}" for o in outcomes))
    print(f"{'all':<12}" + "".join(f"{counts[o]:>13}" for o in outcomes))
    print(f"({time.perf_counter() - start:.0f} s wall)")
    for outcome, lines in examples.items():
        if args.show and outcome != "named error":
            print(f"{outcome}:")
            print("\n".join(lines[: args.show]))


if __name__ == "__main__":
    main()
