"""Seeded fuzzing of scene files: mutate the shipped scenes and count what ``fode run`` does.

    python benchmarks/fuzz_scenes.py [--seed 20] [--n 400] [--time-limit 5] [--show 0]

Every mutant is a shipped scene of ``fode/scenes/data/`` (its ``t_end`` cut to a tenth so a
valid run takes well under a second) with one defect: a value of the wrong type (a boolean,
a string holding a number, a list, a table, a date), a value out of range (0, negative,
nan, inf), a law of another type with one bad or extreme parameter, an extreme value (``k = 1e300``, ``mass = 1e-300``, ``t_end = 1e300``,
``steps_per_contact = 10**9``, ``n = 10**6``, velocity or gravity 1e300, calibration
``e = 1e-300``, ...), a missing required key, an unknown key, or text defects (nesting 3000
deep); plus the defects named in issue 20, one mutant each. One more mutant is valid and must
be accepted: a UTF-8 byte-order mark before the text.

Each mutant is run in this process exactly as ``fode run FILE --no-progress`` (without
``--yes``) under a wall-clock alarm, and counted as:

* ``named error``: exit status 2 with a ``fode run: error:`` message; ``names the key``: the
  message contains the mutated key (or, for an estimate refusal, the work estimate);
* ``traceback``: any other exception;
* ``hang``: still running after ``--time-limit`` seconds; ``slow`` instead when fode's work
  estimate (:func:`fode.scenes.simulate.plan_run`) accepted the run as within its limit;
* ``silent``: exit status 0 (the defect accepted);
* ``failed run``: exit status 1 (accepted, then the run stopped with a failure status).

The valid mutant counts as ``refused valid`` when it is not accepted. ``--show N`` prints the
first N mutants of each outcome but ``named error`` (and N of those too with ``--show-named``).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import datetime
import io
import json
import math
import os
import random
import re
import signal
import sys
import tempfile
from collections import Counter
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "fode" / "scenes" / "data"

POSITIVE = {"mass", "radius", "t_end", "h", "k", "k_unload", "e", "contact_time"}
INTEGER = {"n", "steps_per_contact", "record_every"}
ENUM = {"type", "release", "order_scope", "method"}
VECTOR = {"position", "velocity", "gravity", "point", "normal"}
REQUIRED = {"position", "velocity", "radius", "mass", "type", "n", "point", "normal", "k", "c", "e"}

WRONG_TYPE = [True, False, "0.01", [0.02, 0.02], {"x": 1}, datetime.date(2026, 12, 20)]
OUT_OF_RANGE = [0, -1.0, math.nan, math.inf, -math.inf]
EXTREME = {
    "k": [1e300],
    "c": [1e300],
    "k_unload": [1e300],
    "mass": [1e-300],
    "t_end": [1e300],
    "steps_per_contact": [10**9],
    "n": [10**6],
    "e": [1e-300],
    "contact_time": [1e-300, 1e300],
}


class Hang(BaseException):
    """Raised by the alarm: the run passed the time limit."""


# --------------------------------------------------------------------------- TOML writing
def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (datetime.date, datetime.datetime)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def _aot(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps(data: dict) -> str:
    """TOML text of ``data`` (top-level keys, then tables, then arrays of tables)."""
    lines: list[str] = []

    def table(path: list[str], d: dict) -> None:
        lines.append("[" + ".".join(_key(p) for p in path) + "]")
        for k, v in d.items():
            if not isinstance(v, dict):
                lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in d.items():
            if isinstance(v, dict):
                lines.append(f"{_key(k)} = {_value(v)}")

    for k, v in data.items():
        if not isinstance(v, dict) and not _aot(v):
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in data.items():
        if isinstance(v, dict):
            if all(isinstance(x, dict) for x in v.values()) and v:
                for kk, vv in v.items():
                    table([k, kk], vv)
            else:
                table([k], v)
    for k, v in data.items():
        if _aot(v):
            for entry in v:
                lines.append(f"[[{_key(k)}]]")
                for kk, vv in entry.items():
                    lines.append(f"{_key(kk)} = {_value(vv)}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- mutations
def leaves(d, path=()):
    """Every (path, key, value) of a leaf (a scalar or a vector) of the parsed scene."""
    items = d.items() if isinstance(d, dict) else enumerate(d)
    for k, v in items:
        p = (*path, k)
        if isinstance(v, dict) or _aot(v):
            yield from leaves(v, p)
        else:
            yield p, k, v


def _set(d, path, value) -> None:
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _delete(d, path) -> None:
    for k in path[:-1]:
        d = d[k]
    del d[path[-1]]


def mutate(rng: random.Random, base: dict) -> tuple[dict, str, str]:
    """One defective copy of ``base``: ``(data, description, key)``."""
    data = copy.deepcopy(base)
    cands = list(leaves(data))
    path, key, value = rng.choice(cands)
    key = str(key)
    kind = rng.choice(
        ["type", "type", "range", "extreme", "vector", "missing", "unknown", "simulation", "law"]
    )
    if kind == "law":  # a law of another type with one bad or extreme parameter
        masses = [p["mass"] for p in data.get("particles", []) + data.get("columns", [])]
        m = float(masses[0]) if masses else 0.0042
        which = rng.choice(sorted(data["laws"]))
        pair_mass = m / 2 if which == "particle" else m
        table = rng.choice(
            [
                {"type": "linear", "k": 1e300, "c": 0.4},
                {"type": "linear", "k": 5000.0, "c": 1e300},
                {"type": "linear", "k": 5000.0, "c": -1.0},
                {"type": "linear", "e": 1e-300, "contact_time": 1e-4, "mass": pair_mass},
                {"type": "linear", "e": 0.9, "contact_time": 1e-300, "mass": pair_mass},
                {"type": "linear", "e": 0.9, "contact_time": 1e300, "mass": pair_mass},
                {"type": "linear", "e": 1.5, "contact_time": 1e-4, "mass": pair_mass},
                {"type": "kuwabara-kono", "k": 1e300, "c": 0.4},
                {"type": "kuwabara-kono", "k": 5000.0, "c": 1e300},
                {
                    "type": "kuwabara-kono",
                    "e": 0.8,
                    "contact_time": 1e-300,
                    "mass": pair_mass,
                    "velocity": 0.5,
                },
                {
                    "type": "kuwabara-kono",
                    "e": 0.8,
                    "contact_time": 1e-4,
                    "mass": pair_mass,
                    "velocity": 1e300,
                },
                {
                    "type": "kuwabara-kono",
                    "e": 1e-300,
                    "contact_time": 1e-4,
                    "mass": pair_mass,
                    "velocity": 0.5,
                },
                {"type": "walton-braun", "k": 5000.0, "k_unload": 1e300},
                {"type": "walton-braun", "k": 5000.0, "k_unload": 10.0},
                {"type": "fractional", "k": 5000.0, "c": 0.4, "alpha": 1.5},
                {
                    "type": "fractional",
                    "k": 5000.0,
                    "c": 0.4,
                    "alpha": {"by": "cluster_size", "A": 2.0, "b": 0.5},
                },
                {
                    "type": "fractional",
                    "k": 5000.0,
                    "c": 0.4,
                    "alpha": {"by": "impact_velocity", "thresholds": [True], "values": [0.1, 0.2]},
                },
            ]
        )
        data["laws"][which] = table
        bad = next(
            k
            for k, v in table.items()
            if k != "type" and v in (1e300, 1e-300, -1.0, 1.5, 2.0, 10.0) or isinstance(v, dict)
        )
        return data, f"laws.{which} = {_value(table)}", bad
    if kind == "simulation":
        sim = data.setdefault("simulation", {})
        key, bad = rng.choice(
            [
                ("steps_per_contact", 0),
                ("steps_per_contact", 2.5),
                ("steps_per_contact", True),
                ("steps_per_contact", "50"),
                ("steps_per_contact", 10**9),
                ("record_every", 0),
                ("record_every", 1.5),
                ("record_every", True),
                ("stop_when_separated", "false"),
                ("stop_when_separated", 1),
                ("method", "flmm-trap"),
                ("method", "nope"),
                ("method", 1),
                ("rtol", 2.0),
                ("rtol", "1e-4"),
                ("rtol", True),
                ("atol", -1.0),
                ("h", True),
                ("h", "1e-5"),
                ("t_end", [0.02, 0.02]),
                ("t_end", {"x": 1}),
                ("t_end", True),
            ]
        )
        sim[key] = bad
        return data, f"[simulation] {key} = {_value(bad)}", key
    if kind == "missing":
        req = [c for c in cands if str(c[1]) in REQUIRED]
        if req:
            path, key, value = rng.choice(req)
            key = str(key)
            _delete(data, path)
            return data, f"delete {'.'.join(map(str, path))}", key
        kind = "type"
    if kind == "unknown":
        parent = path[:-1]
        target = data
        for k in parent:
            target = target[k]
        if isinstance(target, dict):
            target[key + "s"] = 1.0
            return data, f"unknown key {'.'.join(map(str, parent))}.{key}s", key + "s"
        kind = "type"
    if kind == "vector":
        vec = [c for c in cands if str(c[1]) in VECTOR]
        path, key, value = rng.choice(vec)
        key = str(key)
        bad = rng.choice(
            [True, "0.1", ["-9.81"], [True], [math.nan], [[0.1]], [], [0.0, 0.0, 0.0, 0.0]]
            + (
                [[-1e300] + list(value[1:])]
                if key in ("velocity", "gravity") and isinstance(value, list)
                else []
            )
            + ([-1e300] if not isinstance(value, list) else [])
        )
        _set(data, path, bad)
        return data, f"{'.'.join(map(str, path))} = {_value(bad)}", key
    if kind == "extreme":
        ext = [c for c in cands if str(c[1]) in EXTREME]
        path, key, value = rng.choice(ext)
        key = str(key)
        bad = rng.choice(EXTREME[key])
        _set(data, path, bad)
        return data, f"{'.'.join(map(str, path))} = {_value(bad)}", key
    if kind == "range":
        pos = [c for c in cands if str(c[1]) in POSITIVE | INTEGER]
        if pos:
            path, key, value = rng.choice(pos)
            key = str(key)
            bad = rng.choice(OUT_OF_RANGE)
            _set(data, path, bad)
            return data, f"{'.'.join(map(str, path))} = {_value(bad)}", key
    # a value of the wrong type
    choices = [w for w in WRONG_TYPE if type(w) is not type(value)]
    if key in ENUM or key == "name":
        choices = [True, 1, 2.5, ["a"], "no-such-" + key] if key in ENUM else [True, 5, ["a"]]
    bad = rng.choice(choices)
    _set(data, path, bad)
    return data, f"{'.'.join(map(str, path))} = {_value(bad)}", key


def issue_cases(bases: dict[str, dict]) -> list[tuple[str, str, str]]:
    """The defects named in issue 20, each as ``(text, description, key)``."""
    out = []

    def case(base: str, edit, desc: str, key: str) -> None:
        data = copy.deepcopy(bases[base])
        edit(data)
        out.append((dumps(data), desc, key))

    def p0(key, value):
        return lambda d: d["particles"][0].__setitem__(key, value)

    def sim(key, value):
        return lambda d: d.setdefault("simulation", {}).__setitem__(key, value)

    def top(key, value):
        return lambda d: d.__setitem__(key, value)

    def plate_law(key, value):
        return lambda d: d["laws"]["plate"].__setitem__(key, value)

    def column(key, value):
        return lambda d: d["columns"][0].__setitem__(key, value)

    case("fig3_stack", p0("mass", True), "issue: mass = true", "mass")
    case("fig3_stack", sim("t_end", True), "issue: t_end = true", "t_end")
    case("fig3_stack", top("gravity", True), "issue: gravity = true", "gravity")
    case("fig3_stack", p0("radius", "0.01"), 'issue: radius = "0.01"', "radius")
    case("fig3_stack", p0("mass", "0.0042"), 'issue: mass = "0.0042"', "mass")
    case("fig3_stack", top("gravity", ["-9.81"]), 'issue: gravity = ["-9.81"]', "gravity")
    case(
        "fig7_column",
        sim("stop_when_separated", "false"),
        'issue: stop_when_separated = "false"',
        "stop_when_separated",
    )
    case("fig3_stack", sim("steps_per_contact", 0), "issue: steps_per_contact = 0", "steps_per_contact")
    case("fig3_stack", sim("t_end", [0.02, 0.02]), "issue: t_end = [0.02, 0.02]", "t_end")
    case("fig3_stack", sim("t_end", {"x": 1}), "issue: t_end = {x = 1}", "t_end")
    case("fig7_column", plate_law("e", 1e-300), "issue: calibration e = 1e-300", "e")
    case("fig7_column", plate_law("contact_time", 1e-300), "issue: contact_time = 1e-300", "contact_time")
    case("fig7_column", plate_law("contact_time", 1e300), "issue: contact_time = 1e300", "contact_time")
    case("fig3_stack", p0("velocity", [-1e300]), "issue: velocity 1e300", "velocity")
    case("fig3_stack", top("gravity", [-1e300]), "issue: gravity 1e300", "gravity")
    case("fig3_stack", sim("method", "flmm-trap"), 'method = "flmm-trap" (fode.solve only)', "method")
    case("fig3_stack", plate_law("k", 1e300), "issue: k = 1e300", "k")
    case("fig3_stack", plate_law("c", 1e300), "issue: c = 1e300", "c")
    case("fig3_stack", p0("mass", 1e-300), "issue: mass = 1e-300", "mass")
    case("fig3_stack", sim("t_end", 1e300), "issue: t_end = 1e300", "t_end")
    case("fig3_stack", sim("steps_per_contact", 10**9), "issue: steps_per_contact = 1e9", "steps_per_contact")
    case("fig7_column", column("n", 10**6), "issue: [[columns]] n = 1e6", "n")
    case("fig7_column", column("n", 3000), "issue: [[columns]] n = 3000", "n")
    deep = "[" * 3000 + "0.1" + "]" * 3000
    text = dumps(bases["fig3_stack"]).replace("t_end = 0.025", f"t_end = {deep}")
    out.append((text, "issue: nesting 3000 deep", "t_end"))
    return out


# --------------------------------------------------------------------------- running
def run_one(path: Path, time_limit: float) -> tuple[str, str]:
    """``(outcome, message)`` of ``fode run path --no-progress`` (see the module doc)."""
    from fode.cli import main

    def alarm(signum, frame):
        raise Hang()

    err, out = io.StringIO(), io.StringIO()
    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, time_limit)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            rc = main(["run", str(path), "--no-progress"])
    except Hang:
        return _hang_or_slow(path, time_limit)
    except SystemExit as exc:  # argparse
        rc = exc.code if isinstance(exc.code, int) else 2
    except BaseException as exc:  # noqa: BLE001 - counting every traceback is the point
        return "traceback", f"{type(exc).__name__}: {exc}"[:300]
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    text = err.getvalue()
    if rc == 0:
        return "silent", out.getvalue().splitlines()[1] if out.getvalue().count("\n") > 1 else ""
    if rc == 1:
        return "failed run", out.getvalue().splitlines()[1] if out.getvalue().count("\n") > 1 else ""
    msg = next((line for line in text.splitlines() if line.startswith("fode run: error:")), "")
    if msg:
        return "named error", msg
    return "traceback", f"exit status {rc}: {text[-300:]}"


def _hang_or_slow(path: Path, time_limit: float) -> tuple[str, str]:
    """A run past the time limit is ``slow`` when fode's own work estimate accepted it (within
    the stated limit: the estimate was asked and answered), else a ``hang``."""
    try:
        from fode.scenes import read_scene
        from fode.scenes.simulate import plan_run
    except ImportError:  # no work estimate in this version
        return "hang", f"still running after {time_limit:g} s"
    try:
        _, estimate = plan_run(read_scene(path))
    except ValueError:
        return "hang", f"still running after {time_limit:g} s"
    return "slow", f"still running after {time_limit:g} s, within the work limit: {estimate}"


def names_key(message: str, key: str) -> bool:
    """The message names the mutated key, or (a refusal by the work estimate) the estimate."""
    return key in message or ("estimate" in message and "--yes" in message)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--n", type=int, default=400, help="random mutants (plus the issue's cases)")
    ap.add_argument("--time-limit", type=float, default=5.0, help="seconds before a run counts as a hang")
    ap.add_argument("--show", type=int, default=0, help="print N mutants of each outcome")
    ap.add_argument("--show-named", action="store_true", help="--show also the named errors")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}; seed {args.seed}; {args.n} random mutants")
    rng = random.Random(args.seed)
    bases = {}
    for f in sorted(DATA.glob("*.toml")):
        data = tomllib.loads(f.read_text())
        data["simulation"]["t_end"] = round(data["simulation"]["t_end"] / 10, 12)
        bases[f.stem] = data
    mutants = list(issue_cases(bases))
    names = sorted(bases)
    for _ in range(args.n):
        base = names[rng.randrange(len(names))]
        data, desc, key = mutate(rng, bases[base])
        mutants.append((dumps(data), f"{base}: {desc}", key))
    counts: Counter = Counter()
    named_key = 0
    examples: dict[str, list[str]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i, (text, desc, key) in enumerate(mutants):
            path = Path(tmp) / f"mutant{i}.toml"
            path.write_text(text)
            outcome, msg = run_one(path, args.time_limit)
            counts[outcome] += 1
            if outcome == "named error" and names_key(msg, key):
                named_key += 1
            examples.setdefault(outcome, []).append(f"  {desc}\n      -> {msg}")
        valid = Path(tmp) / "bom.toml"
        valid.write_bytes(b"\xef\xbb\xbf" + dumps(bases["fig3_stack"]).encode())
        valid_outcome, valid_msg = run_one(valid, 60.0)
    total = len(mutants)
    print(f"{total} defective scene files (each a shipped scene with one defect):")
    for outcome in ("named error", "traceback", "hang", "slow", "silent", "failed run"):
        print(f"  {outcome:<12} {counts[outcome]:>4}")
    print(
        f"  named errors naming the mutated key (or the work estimate): {named_key} of {counts['named error']}"
    )
    ok = valid_outcome in ("silent", "failed run")
    print(f"valid file with a UTF-8 byte-order mark: {'accepted' if ok else 'refused valid: ' + valid_msg}")
    for outcome, lines in examples.items():
        if args.show and (outcome != "named error" or args.show_named):
            print(f"{outcome}:")
            print("\n".join(lines[: args.show]))


if __name__ == "__main__":
    main()
