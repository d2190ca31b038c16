"""Run the paper's controller on each posture suite ``balance`` task and print the returns.

For every domain of :mod:`posture_mj.suite` with a ``balance`` task, the model's paper
controller (``state_feedback`` for the DIP, ...) acts through
:class:`posture_mj.suite.policy.ControllerPolicy`; zero torque and uniform random actions are the
baselines.  Each line gives the mean episode return (sum of per-step rewards in [0, 1]) over the
seeds and the mean episode length in steps.

    .venv/bin/python scripts/suite_balance.py [--episodes 3] [--time-limit 10] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from posture_mj import suite
from posture_mj.errors import PostureError
from posture_mj.suite import policy as policies


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3, help="episodes per policy (seeds)")
    parser.add_argument("--time-limit", type=float, default=10.0, help="episode length (s)")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--domains", nargs="*", default=None,
                        help=f"domains (default: all with a balance task: "
                             f"{', '.join(d for d, t in suite.ALL_TASKS if t == 'balance')})")
    args = parser.parse_args(argv)
    if args.episodes < 1 or not args.time_limit > 0:
        parser.error("--episodes must be >= 1 and --time-limit > 0")
    domains = args.domains or [d for d, t in suite.ALL_TASKS if t == "balance"]
    print(f"{'domain':<18} {'policy':<22} {'return':>9} {'steps':>7}")
    for domain in domains:
        makers = {
            "paper": lambda env, seed: policies.ControllerPolicy(env),
            "zero torque": lambda env, seed: policies.zero_policy(env),
            "uniform random": policies.uniform_random_policy,
        }
        for label, make in makers.items():
            returns, lengths, name = [], [], label
            for k in range(args.episodes):
                seed = args.seed + k
                try:
                    env = suite.load(domain, "balance",
                                     task_kwargs={"random": seed, "time_limit": args.time_limit})
                except PostureError as exc:
                    print(f"error: {exc}", file=sys.stderr)
                    return 2
                policy = make(env, seed)
                if label == "paper":
                    name = f"paper ({policy.controller.name})"
                total, steps = policies.episode_return(env, policy)
                returns.append(total)
                lengths.append(steps)
            print(f"{domain:<18} {name:<22} {np.mean(returns):9.1f} {np.mean(lengths):7.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
