#!/usr/bin/env python
"""Evolve a swimming animat end to end: ``python scripts/run_esp.py --help``."""

import sys

from warp_animats.cli import main

if __name__ == "__main__":
    sys.exit(main())
