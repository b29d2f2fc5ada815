"""``fode convergence``: the EOC of fode's methods on a problem defined in the user's own file.

    fode convergence my_problem.py:problem --methods pece,pi-rect --n-min 64 --n-max 1024
    fode convergence mypackage.models:oscillator --reference successive,finest --norm max

``FILE.py:FUNCTION`` (or ``MODULE:FUNCTION``; FUNCTION defaults to ``problem``) names a function
taking no arguments that returns a dict (or an object with these attributes)::

    {"fun": f, "t_span": (t0, T), "y0": y0, "alpha": a,          # required
     "exact": y_of_t, "options": {...}, "jac": J, "name": "..."}   # optional

Without ``exact`` the study is reference-free (successive refinements). Prints the EOC tables and
writes NAME.csv, NAME.png (log-log error against N) and NAME.md into ``--out``.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import re
import sys
import traceback
from pathlib import Path
from typing import Any

import numpy as np

HELP = "EOC study of fode's methods on a problem from your own Python file (FILE.py:FUNCTION)"

_FORMAT = (
    "FUNCTION must take no arguments and return a dict with fun, t_span, y0, alpha "
    "(optional: exact, options, jac, name)"
)


#: parameter of fode.studies.convergence -> the flag that sets it (longest names first)
_FLAGS = (
    ("reference_n_steps", "--reference-n"),
    ("reference", "--reference"),
    ("n_steps", "--n-steps (or --n-min/--n-max)"),
    ("component", "--component"),
)


class UserProblemError(ValueError):
    """The user's problem file or function is missing or returns the wrong thing."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from fode.solvers.solve import METHODS
    from fode.studies.convergence import REFERENCES

    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = (
        "The function returns a dict: {'fun': f(t, y), 't_span': (t0, T), 'y0': [...], "
        "'alpha': a, 'exact': y(t) (optional), 'options': {...} (optional)}.\n"
        "Example: examples/my_problem.py."
    )
    parser.add_argument(
        "problem",
        metavar="FILE.py:FUNCTION",
        help="a Python file (or importable module) and the function in it that returns "
        "the problem; FUNCTION defaults to 'problem'",
    )
    parser.add_argument(
        "--methods",
        default="pece",
        metavar="LIST",
        help=f"comma-separated fode methods ({', '.join(METHODS)}) or 'all'; default pece",
    )
    parser.add_argument(
        "--n-min", type=int, default=64, metavar="N", help="smallest number of steps N (default 64)"
    )
    parser.add_argument(
        "--n-max",
        type=int,
        default=1024,
        metavar="N",
        help="largest N (default 1024); N doubles from --n-min up to it",
    )
    parser.add_argument(
        "--n-steps",
        default=None,
        metavar="N1,N2,...",
        help="explicit step counts instead of --n-min/--n-max (a constant factor apart "
        "for the reference-free modes)",
    )
    parser.add_argument(
        "--reference",
        default="auto",
        metavar="LIST",
        help=f"comma-separated, from {', '.join(REFERENCES)}; 'auto' (default): exact "
        "where the problem gives 'exact', else successive",
    )
    parser.add_argument(
        "--norm",
        default="final",
        choices=("final", "max"),
        help="final: |.| at T (default); max: maximum over the (coarse) grid",
    )
    parser.add_argument(
        "--component",
        type=int,
        default=None,
        metavar="K",
        help="measure only this component (default: max over components)",
    )
    parser.add_argument(
        "--reference-n",
        type=int,
        default=None,
        metavar="N",
        help="N of the fine run of --reference finest (default 16 x the largest N)",
    )
    parser.add_argument(
        "--out",
        default="fode-convergence",
        metavar="DIR",
        help="folder for NAME.csv, NAME.png, NAME.md (default fode-convergence/)",
    )


def _last_user_line(exc: BaseException, filename: str) -> str:
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if f.filename == filename]
    return f" (line {frames[-1].lineno})" if frames else ""


def load_problem(spec: str) -> tuple[Any, str]:
    """Import ``FILE.py:FUNCTION`` or ``MODULE:FUNCTION``, call FUNCTION() and check the result.

    Returns ``(StudyProblem, default name)``; raises :class:`UserProblemError` naming what is wrong.
    """
    from fode.studies.convergence import as_study_problem

    target, sep, func = spec.rpartition(":")
    if not sep or not func.isidentifier():
        target, func = spec, "problem"
    if not target:
        raise UserProblemError(f"no file or module before ':' in {spec!r} (give FILE.py:FUNCTION)")
    path = Path(target)
    if target.endswith(".py") or path.exists() or "/" in target or "\\" in target:
        if not path.is_file():
            raise UserProblemError(f"no such file: {target!r} (give FILE.py:FUNCTION or MODULE:FUNCTION)")
        where = str(path)
        mod_name = "fode_user_problem_" + re.sub(r"\W", "_", path.stem)
        module_spec = importlib.util.spec_from_file_location(mod_name, path)
        if module_spec is None or module_spec.loader is None:
            raise UserProblemError(f"{where} cannot be imported as Python (it must end in .py)")
        module = importlib.util.module_from_spec(module_spec)
        sys.path.insert(0, str(path.resolve().parent))
        try:
            module_spec.loader.exec_module(module)
        except Exception as exc:  # noqa: BLE001 - the user's code; report it with its line
            raise UserProblemError(
                f"importing {where} raised {type(exc).__name__}: {exc}{_last_user_line(exc, str(path))}"
            ) from exc
        finally:
            sys.path.remove(str(path.resolve().parent))
    else:
        where = target
        try:
            module = importlib.import_module(target)
        except ModuleNotFoundError as exc:
            raise UserProblemError(f"{target!r} is neither a file nor an importable module ({exc})") from exc
        except Exception as exc:  # noqa: BLE001
            raise UserProblemError(f"importing module {target!r} raised {type(exc).__name__}: {exc}") from exc
    if not hasattr(module, func):
        defined = sorted(
            k
            for k, v in vars(module).items()
            if callable(v) and not k.startswith("_") and getattr(v, "__module__", None) == module.__name__
        )
        hint = f"; it defines {', '.join(defined)}" if defined else ""
        raise UserProblemError(f"{where} has no function {func!r}{hint}")
    fn = getattr(module, func)
    if not callable(fn):
        raise UserProblemError(f"{where}:{func} is a {type(fn).__name__}, not a function; {_FORMAT}")
    try:
        obj = fn()
    except TypeError as exc:
        raise UserProblemError(f"calling {where}:{func}() failed: {exc}; {_FORMAT}") from exc
    except Exception as exc:  # noqa: BLE001
        raise UserProblemError(
            f"{where}:{func}() raised {type(exc).__name__}: {exc}"
            f"{_last_user_line(exc, str(path) if where == str(path) else '')}"
        ) from exc
    if obj is None or isinstance(obj, (list, tuple, str, int, float)):
        raise UserProblemError(f"{where}:{func}() returned {type(obj).__name__}, not a dict; {_FORMAT}")
    try:
        prob = as_study_problem(obj, where=f"the value returned by {where}:{func}()")
    except ValueError as exc:
        raise UserProblemError(str(exc)) from exc
    return prob, prob.name or func


def _steps(args: argparse.Namespace) -> list[int]:
    if args.n_steps is not None:
        try:
            return [int(v) for v in args.n_steps.split(",")]
        except ValueError:
            raise ValueError(f"--n-steps must be comma-separated integers, got {args.n_steps!r}") from None
    from fode.solvers.solve import MAX_UNIFORM_VALUES

    if args.n_max > MAX_UNIFORM_VALUES:
        raise ValueError(
            f"--n-max must be at most {MAX_UNIFORM_VALUES:.0e} (a uniform run's size), got {args.n_max}"
        )
    if args.n_min < 1 or args.n_max < 2 * args.n_min:
        raise ValueError(f"--n-min must be >= 1 and --n-max >= 2 x --n-min, got {args.n_min}, {args.n_max}")
    steps, n = [], args.n_min
    while n <= args.n_max:
        steps.append(n)
        n *= 2
    return steps


def run(args: argparse.Namespace) -> int:
    from fode.solvers.solve import METHODS
    from fode.studies.convergence import ConvergenceStudy, ConvergenceTable, convergence
    from fode.studies.convergence_plot import plot_convergence

    def fail(message: str, status: int = 2) -> int:
        print(f"fode convergence: error: {message}", file=sys.stderr)
        return status

    from fode.outputs import (
        OutputPathError,
        OutputSet,
        announce,
        check_output_dir,
        sigterm_as_sigint,
        write_text,
    )

    try:
        out = check_output_dir(args.out, "--out")
    except OutputPathError as exc:
        return fail(str(exc))
    try:
        prob, name = load_problem(args.problem)
    except UserProblemError as exc:
        return fail(str(exc))
    methods = list(METHODS) if args.methods.strip() == "all" else [m.strip() for m in args.methods.split(",")]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        return fail(
            f"--methods: unknown method(s) {', '.join(bad)}; choose from {', '.join(METHODS)} or 'all'"
        )
    reference = None if args.reference.strip() == "auto" else [r.strip() for r in args.reference.split(",")]
    stem = re.sub(r"[^\w.-]+", "_", name) or "convergence"
    n_comp = np.atleast_2d(np.asarray(prob.y0, dtype=float)).shape[1]
    if args.component is not None and not -n_comp <= args.component < n_comp:
        return fail(
            f"--component: component must be in [0, {n_comp}) for this problem's {n_comp} component(s), got {args.component}"
        )
    from fode.solvers.solve import MAX_UNIFORM_VALUES, solve

    if args.reference_n is not None and args.reference_n * n_comp > MAX_UNIFORM_VALUES:
        return fail(
            f"--reference-n must be at most {MAX_UNIFORM_VALUES // n_comp:.0e} for this problem's "
            f"{n_comp} component(s) (a uniform run holds at most {MAX_UNIFORM_VALUES:.0e} values), "
            f"got {args.reference_n}"
        )
    outputs = OutputSet(out, stem, [f"{stem}.csv", f"{stem}.png", f"{stem}.md"])

    begun: list[bool] = []

    def solver(*a: Any, **kw: Any) -> Any:
        # the output set is begun (an earlier study's files of this name removed) only when the
        # first run starts: convergence() checks every argument before it, so a bad flag leaves
        # the earlier files and no manifest
        if not begun:
            outputs.begin()
            begun.append(True)
        return solve(*a, **kw)

    try:
        steps = _steps(args)
        with sigterm_as_sigint():  # SIGTERM stops the study as Ctrl-C does
            study = convergence(
                prob,
                methods=methods,
                n_steps=steps,
                norm=args.norm,
                reference=reference,
                reference_n_steps=args.reference_n,
                component=args.component,
                problem=name,
                solver=solver,
            )
    except ValueError as exc:
        message = str(exc)
        flag = next((f for name, f in _FLAGS if message.startswith(name)), None)
        if begun:
            _finish(outputs, "failed", message)
        return fail(f"{flag}: {message}" if flag else message)
    except RuntimeError as exc:
        if begun:
            _finish(outputs, "failed", str(exc))
        return fail(f"a run failed: {exc}", status=1)
    except OSError as exc:
        return fail(f"{out}: {exc}", status=1)
    except KeyboardInterrupt:
        if not begun:
            return fail("interrupted before the study started; nothing was written", 130)
        _finish(outputs, "interrupted", "interrupted (Ctrl-C or SIGTERM) during the study")
        return fail("interrupted before the study finished; nothing but the manifest was written", 130)
    assert isinstance(study, ConvergenceStudy) and all(isinstance(t, ConvergenceTable) for t in study)
    text = (
        f"# Convergence study: {name}\n\n"
        f"Problem from `{args.problem}`; N = {', '.join(map(str, steps))}.\n\n"
        f"{study.summary_markdown()}\n\n{study.to_markdown()}\n"
    )
    print(text)
    try:
        with outputs:
            study.write_csv(out / f"{stem}.csv")
            plot_convergence(study.tables, out / f"{stem}.png", title=name)
            write_text(out / f"{stem}.md", text)
    except OSError as exc:
        _finish(outputs, "write-failed", str(exc))
        written = ", ".join(str(p) for p in outputs.files) or "nothing"
        return fail(f"the study's files were not all written ({exc}); written: {written}", status=1)
    outputs.finish(complete=True)
    announce("fode convergence", [*outputs.files, outputs.manifest])
    return 0


def _finish(outputs, status: str, reason: str) -> None:
    """Mark the output set partial (quietly: on a full disk even the manifest may fail)."""
    try:
        outputs.finish(False, status, reason)
    except OSError:
        pass
