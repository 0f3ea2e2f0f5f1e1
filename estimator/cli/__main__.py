"""`python -m estimator.cli` runs the `maghand` command."""

from estimator.cli import exit_with, main

exit_with(main())
