"""Reference-free convergence orders of problems with no closed form, beside exact-solution orders.

    python examples/convergence_own_problem.py [--out DIR] [--n-max 8192]

Two pairs of equations with the same order, hence the same regularity (solution ~ t^a) and the
same theoretical EOC at T:

* a = 0.5: ``D^a y = -y`` (exact: Mittag-Leffler E_a(-t^a), mpmath) and ``D^a y = -sin(y)``,
  ``y(0) = 1`` (no closed form); theory pi-rect 1, pece 1 + a, pi-trap 1 + a, flmm-trap 2.
* a = 1.5: ``D^a y = -y``, ``y'(0) = 0`` (exact) and the fractional pendulum
  ``D^a y = -sin(y)`` of ``examples/my_problem.py`` (no closed form); theory 1, 2, 2, 2.

The exact problems are measured both against their exact solution and reference-free
(successive refinements), which shows that the two agree; the nonlinear ones only
reference-free. Writes convergence_own_problem.md/.csv and one PNG per order into DIR.
"""

import argparse
import math
from pathlib import Path

import numpy as np

from fode.commands.convergence import load_problem
from fode.studies.convergence import ConvergenceStudy, convergence
from fode.studies.convergence_plot import plot_convergence
from fode.verification.exact import relaxation

METHODS = ("pi-rect", "pece", "pi-trap", "flmm-trap")
TOLERANCE = 0.1  # |EOC - theory| judged on the finest pair


def sine_relaxation(a: float) -> dict:
    """``D^a y = -sin(y)``, ``y(0) = 1`` on [0, 1]: no closed form."""
    return {
        "name": f"sin-relax-a{a:g}",
        "fun": lambda t, y: -np.sin(y),
        "jac": lambda t, y: np.array([[-np.cos(y[0])]]),
        "t_span": (0.0, 1.0),
        "y0": [1.0],
        "alpha": a,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="fode-examples", help="output folder (default fode-examples/)")
    parser.add_argument("--n-max", type=int, default=8192, help="largest N (N doubles from 64; default 8192)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    steps = [64 * 2**k for k in range(int(math.log2(args.n_max / 64)) + 1)]
    if len(steps) < 3:
        parser.error("--n-max must be at least 256 (three step counts)")

    pendulum, _ = load_problem(str(Path(__file__).with_name("my_problem.py")) + ":problem")
    cases = [  # (order, exact problem, problem without closed form)
        (0.5, relaxation(0.5), sine_relaxation(0.5)),
        (1.5, relaxation(1.5), pendulum),
    ]
    summary = [
        "| a | equation | closed form | reference | method | theory | EOC, last 3 pairs | ok |",
        "|---:|---|---|---|---|---:|---|---|",
    ]
    tables, counts = [], {"yes": 0, "approaching": 0, "NO": 0}
    for a, exact_p, free_p in cases:
        theory = {m: float(exact_p.expected_order[m]) for m in METHODS}
        with_exact = convergence(
            exact_p,
            methods=METHODS,
            n_steps=steps,
            reference=["exact", "successive"],
            problem=f"D^{a:g} y = -y",
        )
        without = convergence(
            free_p,
            methods=METHODS,
            n_steps=steps,
            reference="successive",
            problem=("D^1.5 y = -sin y (pendulum, T = 4)" if a == 1.5 else f"D^{a:g} y = -sin y"),
        )
        assert isinstance(with_exact, ConvergenceStudy) and isinstance(without, ConvergenceStudy)
        for study, closed in ((with_exact, "yes (Mittag-Leffler)"), (without, "no")):
            for t in study:
                dev = np.abs(t.eoc[-3:] - theory[t.method])
                ok = dev[-1] <= TOLERANCE
                approaching = not ok and bool(np.all(np.diff(dev) < 0)) and dev[-1] < 2.5 * TOLERANCE
                verdict = "yes" if ok else ("approaching" if approaching else "NO")
                counts[verdict] += 1
                summary.append(
                    f"| {a:g} | {t.problem} | {closed} | {t.reference} | {t.method} | "
                    f"{theory[t.method]:g} | {', '.join(f'{v:.3f}' for v in t.eoc[-3:])} | "
                    f"{verdict} |"
                )
        tables += list(with_exact) + list(without)
        plot_convergence(
            [t for t in with_exact if t.reference == "exact"] + list(without),
            out / f"convergence_own_problem_a{a:g}.png",
            title=f"order a = {a:g}: D^a y = -y (exact) and D^a y = -sin y (reference-free)",
        )
    study = ConvergenceStudy(tables=tables)
    study.write_csv(out / "convergence_own_problem.csv")
    text = (
        "# Reference-free EOC next to exact-solution EOC\n\n"
        f"N = {', '.join(map(str, steps))}; error or difference at T; 'successive' rows measure "
        "|y_N - y_2N| (no reference solution), 'exact' rows |y_N - y(T)|. ok: |EOC - theory| <= "
        f"{TOLERANCE} on the finest pair; approaching: not yet, but |EOC - theory| shrinks over the "
        "last three pairs.\n\n" + "\n".join(summary) + "\n\n" + study.to_markdown() + "\n"
    )
    (out / "convergence_own_problem.md").write_text(text)
    print("\n".join(summary))
    print(
        f"\n{counts['yes']} EOCs within {TOLERANCE} of theory, {counts['approaching']} approaching it "
        f"(|EOC - theory| shrinking over the last 3 pairs), {counts['NO']} off; tables in "
        f"{out / 'convergence_own_problem.md'}, plots {out}/convergence_own_problem_a*.png"
    )


if __name__ == "__main__":
    main()
