#!/usr/bin/env python3
"""Run the benchmark suite (same as `scara-mj bench`)."""

import sys

from scara_mj.apps.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
