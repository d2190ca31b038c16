#!/usr/bin/env python
"""Rollout benchmark (same as ``posture-mj bench``): us per path-step against peers.

Usage: python scripts/bench_rollout.py [--quick] [--json out/bench.json] [--threads N]
"""

import sys

from posture_mj.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
