"""Paper Fig. 2: a particle falling under gravity onto a plate, the linear law (Eq. 14) against
the fractional law (Eq. 15) with the same k, c, and the misfit between the two trajectories as
a function of the fractional order.

    python examples/fig2_falling_particle.py [--quick] [--out DIR]

Parameters (the paper's particle; our choice of drop): m = 0.0042 kg, dropped 0.03 m above the
plate with downward speed 0.2 m/s, g = 9.81 m/s^2, window 0.3 s. (a) k = 5000 N/m, c = 0.4
kg/s (the paper reports alpha = 0.065). (b) k = c = 10, 20, 50 (10 and 50 with --quick; N/m, kg/s; "of almost equal
magnitude", the paper states no values and reports alpha = 0.7), with the Fig. 2(a) pair as the
contrast. Misfit = RMS height difference over the window / drop height. Writes
fig2_falling_particle.png, fig2b_misfit.png and fig2_fit.json into DIR.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from _common import add_out, out_dir, parser, report_written

from fode.reproduce.rebound import fig2

FILES = ["fig2_falling_particle.png", "fig2b_misfit.png", "fig2_fit.json"]


def main() -> None:
    p = parser(__doc__)
    p.add_argument(
        "--quick", action="store_true", help="11 orders, pairs k = c = 10 and 50 only, coarser steps"
    )
    add_out(p)
    args = p.parse_args()
    out = out_dir(args)
    with tempfile.TemporaryDirectory() as tmp:
        _, info = fig2(Path(tmp), args.quick)
        for name in FILES:
            (out / name).write_bytes((Path(tmp) / name).read_bytes())
    print(
        f"Fig. 2: misfit of the fractional trajectory against the linear one, "
        f"{len(info['pairs'][0]['alpha'])} orders in [0, 1], {info['cpu_s']:.1f} s CPU"
    )
    for e in info["pairs"]:
        at = dict(zip(e["alpha"], e["misfit"], strict=False))

        def fmt(x):
            return "failed" if x is None else f"{x:.3g}"

        print(
            f"  k = {e['k']:g} N/m, c = {e['c']:g} kg/s: minimum {e['misfit_min']:.3g} at alpha = "
            f"{e['alpha_min']:g}; misfit at 0.065: {fmt(at.get(0.065))}, at 0.7: {fmt(at.get(0.7))}"
            + (
                f"; failed runs at alpha = {', '.join(f'{a:g}' for a, _ in e['failed'])}"
                if e["failed"]
                else ""
            )
        )
    report_written(out, FILES)


if __name__ == "__main__":
    main()
