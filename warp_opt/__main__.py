"""``python -m warp_opt``: the warp-opt command line."""
import sys

from warp_opt.cli import main

sys.exit(main())
