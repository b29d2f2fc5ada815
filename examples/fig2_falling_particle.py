"""Paper Fig. 2: a particle falling under gravity on a plate, linear law (Eq. 14) against the
fractional law (Eq. 15), with the fractional order fitted so that the trajectories match.

    python examples/fig2_falling_particle.py [--quick] [--out fig2.png]

Parameters (the paper's particle; our choice of drop): m = 0.0042 kg, dropped 0.03 m above
the plate with downward speed 0.2 m/s, g = 9.81 m/s^2; (a) k = 5000 N/m, c = 0.4 kg/s (four
orders of magnitude apart; the paper fits alpha = 0.065), (b) k = 50 N/m, c = 20 kg/s (same
magnitude; the paper's values are not stated, it reports alpha = 0.7).
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from fode.contact.report import fig2


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="no trajectory fit (restitution-matched alpha)")
    p.add_argument("--out", default="fig2_falling_particle.png")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        text, info = fig2(Path(tmp), args.quick)
        Path(args.out).write_bytes((Path(tmp) / "fig2_falling_particle.png").read_bytes())
    for label, entry in info.items():
        rms = "not fitted (--quick)" if entry["rms_m"] is None else f"{entry['rms_m'] * 1e3:.4f} mm"
        print(f"({label}) k = {entry['k']:g} N/m, c = {entry['c']:g} kg/s: alpha = {entry['alpha_fit']:.4f}, "
              f"RMS height difference {rms}, "
              f"contacts linear/fractional {entry['linear_contacts']}/{entry['fractional_contacts']}")
        if "alpha_restitution_matched" in entry:
            print(f"    restitution-matched alpha (Mittag-Leffler, unloaded): {entry['alpha_restitution_matched']:.4f}")
    print(json.dumps({k: {kk: v for kk, v in e.items() if kk != 'scan'} for k, e in info.items()}, indent=1))
    print(f"figure written to {args.out}")


if __name__ == "__main__":
    main()
