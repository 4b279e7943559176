import sys

from sliding_star.scenarios.cli import main

sys.exit(main())
