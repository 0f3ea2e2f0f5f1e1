"""`python -m estimator`: the maghand command line."""

import sys

from estimator.cli import main

sys.exit(main())
