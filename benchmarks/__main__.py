"""``python -m benchmarks``: see benchmarks/README.md."""

from benchmarks.solvers import main

raise SystemExit(main())
