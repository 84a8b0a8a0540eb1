"""``python -m cosim``: see cosim.cli."""
from cosim.cli import main

raise SystemExit(main())
