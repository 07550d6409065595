"""Reproduce the seed paper's Table 2: ten 6-DOF starts over the default scene, the paper's
final errors beside this suite's SMM, then every controller's convergence.

Usage: python examples/reproduce_paper_table2.py [--controllers A,B] [--max-steps N]

Same as ``smm-gym reproduce paper-table2``. The starts (the paper's initial pose errors, m
and deg) are the ``paper-table2`` scenario; success is below 1 mm and 0.1 deg.
"""

from __future__ import annotations

import argparse

from smm_gym.evaluation.reproduce import DEFAULT_CONTROLLERS, markdown, reproduce


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS))
    parser.add_argument("--max-steps", type=int, default=800)
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    controllers = tuple(args.controllers.split(","))
    results = reproduce("paper-table2", controllers, args.max_steps, args.workers)
    print(markdown("paper-table2", results))


if __name__ == "__main__":
    main()
