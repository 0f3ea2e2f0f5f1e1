"""`python -m estimator`: the maghand command line."""

from estimator.cli import exit_with, main

exit_with(main())
