"""Paper Fig. 2: a particle falling under gravity onto a plate, the linear law (Eq. 14) against
the fractional law (Eq. 15), with the fractional order fitted so that the trajectories match.

    python examples/fig2_falling_particle.py [--quick] [--out DIR]

Parameters (the paper's particle; our choice of drop): m = 0.0042 kg, dropped 0.03 m above
the plate with downward speed 0.2 m/s, g = 9.81 m/s^2; (a) k = 5000 N/m, c = 0.4 kg/s (four
orders of magnitude apart; the paper fits alpha = 0.065), (b) k = 50 N/m, c = 20 kg/s (same
magnitude; the paper's values are not stated, it reports alpha = 0.7). Writes
fig2_falling_particle.png into DIR.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from _common import add_out, out_dir, parser, report_written

from fode.contact.report import fig2


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--quick", action="store_true",
                   help="no trajectory fit: use the restitution-matched order instead")
    add_out(p)
    args = p.parse_args()
    out = out_dir(args)
    with tempfile.TemporaryDirectory() as tmp:
        _, info = fig2(Path(tmp), args.quick)
        (out / "fig2_falling_particle.png").write_bytes(
            (Path(tmp) / "fig2_falling_particle.png").read_bytes())
    print("Fig. 2: falling particle, linear law against the fractional law")
    for label, entry in info.items():
        rms = "not fitted (--quick)" if entry["rms_m"] is None else f"{entry['rms_m'] * 1e3:.4f} mm"
        print(f"  ({label}) k = {entry['k']:g} N/m, c = {entry['c']:g} kg/s: alpha = "
              f"{entry['alpha_fit']:.4f}, RMS height difference {rms}, contacts "
              f"linear/fractional {entry['linear_contacts']}/{entry['fractional_contacts']}")
    report_written(out, ["fig2_falling_particle.png"])


if __name__ == "__main__":
    main()
