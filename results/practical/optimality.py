"""How close the practical RIS's per-slot phases (``practical.best_phases``) are to the global
optimum at M = 90, on the paper's scenario: the record behind the optimality claim of
docs/results/practical-ris.md.

On each of ``--draws`` test draws, at ``--slots`` positions along the straight flight q0 -> qF
(and the same number on the segment from the user to the RIS, where the two links are
comparable), three values of max |h_UG + sum_i c_i beta(theta_i) e^{j theta_i}| are compared:

* ``best_phases``: the scan over the direction psi (64 points) and the Newton refinements;
* a dense scan: |S| with the exact inner solution theta*(psi - arg c_i) at 4096 directions
  psi, the best kept: a global search over psi's circle (spacing 1.5e-3 rad);
* the paper's element-wise alternating optimisation (AO: each phase in turn maximises the
  modulus with the others fixed, on a grid of 4096 phases, 10 sweeps) from eq. (12)'s phases
  and from 4 random starts, the best kept.

Run from the repository root::

    PYTHONPATH=. python results/practical/optimality.py --draws 5 --slots 4 --overwrite

It writes optimality.json and optimality.md next to this file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ris_uav_env import Scenario, draw_flight
from ris_uav_env.channel import cascade_coefficients, optimal_phases
from ris_uav_env.practical import Reflection, best_phases, support_phase
from ris_uav_env.records import claim_outputs, command_line, provenance, provenance_markdown, write_json, write_text
from ris_uav_env.seeds import test_seeds

HERE = Path(__file__).resolve().parent
DENSE = 4096


def dense_scan(reflection: Reflection, a0: complex, c: np.ndarray) -> float:
    """max over 4096 directions psi of |S| with every element at theta*(psi - arg c_i)."""
    psi = np.arange(DENSE) * (2 * np.pi / DENSE)
    theta = support_phase(reflection, psi[:, None] - np.angle(c))
    modulus = np.abs(a0 + (c * reflection.coefficient(theta)).sum(-1))
    return float(modulus.max())


def alternating(reflection: Reflection, a0: complex, c: np.ndarray, theta: np.ndarray, sweeps: int = 10) -> float:
    """The element-wise AO from ``theta``: |S| at its end."""
    grid = np.arange(4096) * (2 * np.pi / 4096)
    P = reflection.coefficient(grid)
    theta = np.array(theta, dtype=float)
    terms = c * reflection.coefficient(theta)
    total = a0 + terms.sum()
    for _ in range(sweeps):
        for m in range(c.size):
            rest = total - terms[m]
            k = int(np.argmax(np.abs(rest + c[m] * P)))
            theta[m] = grid[k]
            terms[m] = c[m] * P[k]
            total = rest + terms[m]
    return float(abs(a0 + np.sum(c * reflection.coefficient(theta))))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--draws", type=int, default=5, help="test draws (default 5)")
    parser.add_argument("--slots", type=int, default=4, help="positions per path and draw (default 4)")
    parser.add_argument("--out", type=Path, default=HERE, help="output folder (default this script's)")
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier run's files")
    args = parser.parse_args(argv)
    if args.draws < 1 or args.slots < 1:
        print("optimality.py: error: --draws and --slots must be >= 1", file=sys.stderr)
        return 2
    try:
        outputs = claim_outputs([args.out / f"optimality.{ext}" for ext in ("json", "md")], args.overwrite)
    except (ValueError, OSError) as exc:
        print(f"optimality.py: error: {exc}", file=sys.stderr)
        return 2
    sc = Scenario()
    reflection = Reflection()
    rng = np.random.default_rng(0)
    t = np.linspace(0.05, 0.95, args.slots)
    flight = np.asarray(sc.q_0) + np.multiply.outer(t, np.subtract(sc.q_F, sc.q_0))
    between = np.asarray(sc.w_G) + np.multiply.outer(t, np.subtract(sc.w_R, sc.w_G))
    positions = np.concatenate([flight, between])
    rows = []
    for seed in test_seeds(args.draws):
        channel, _ = draw_flight(sc, seed)
        for x, y in positions:
            a0, c = cascade_coefficients(sc, channel, x, y)
            a0 = complex(a0)
            ours = float(best_phases(reflection, a0, c)[1])
            dense = dense_scan(reflection, a0, c)
            starts = [optimal_phases(sc, channel, x, y)] + [rng.uniform(0, 2 * np.pi, sc.M) for _ in range(4)]
            ao = max(alternating(reflection, a0, c, s) for s in starts)
            rows.append(
                {
                    "seed": seed,
                    "x": float(x),
                    "y": float(y),
                    "best_phases": ours,
                    "dense_scan": dense,
                    "alternating_best_of_5": ao,
                    "dense_over_ours": dense / ours - 1,
                    "ao_over_ours": ao / ours - 1,
                }
            )
    record = {
        **provenance(command_line(argv, program="python results/practical/optimality.py")),
        "M": sc.M,
        "beta": {"beta_min": reflection.beta_min, "phi": reflection.phi, "alpha": reflection.alpha},
        "slots": len(rows),
        "max_dense_over_ours": max(r["dense_over_ours"] for r in rows),
        "max_ao_over_ours": max(r["ao_over_ours"] for r in rows),
        "min_ao_over_ours": min(r["ao_over_ours"] for r in rows),
        "rows": rows,
    }
    text = "\n".join(
        [
            "# Practical RIS: optimality of the per-slot phases at M = 90",
            "",
            *provenance_markdown(record),
            "",
            f"{len(rows)} slots ({args.draws} test draws x {len(positions)} positions), beta_min = 0.2, phi = 0.43 pi,"
            " alpha = 1.6. Values are relative excesses over `best_phases`' modulus (positive: the other search"
            " found more).",
            "",
            "| search | largest excess | smallest excess |",
            "|---|---|---|",
            f"| dense scan over psi (4096 directions) | {record['max_dense_over_ours']:.2e} "
            f"| {min(r['dense_over_ours'] for r in rows):.2e} |",
            f"| element-wise AO, best of 5 starts | {record['max_ao_over_ours']:.2e} "
            f"| {record['min_ao_over_ours']:.2e} |",
            "",
        ]
    )
    write_json(outputs[0], record)
    write_text(outputs[1], text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
