import sys

from warp_opt.cli import main

sys.exit(main())
