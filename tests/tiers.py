"""The test tiers. `make test` is the fast tier: every behaviour, small fuzzing profile, no test
over a few seconds; `make test-all` adds the `slow` and `accuracy` markers' tests and the full
fuzzing profile (`--hypothesis-profile=full`).

Hypothesis profiles: "fast" (the default) runs FAST_SHARE of each property's examples, "full"
all of them; the pinned @example cases run in both.
"""

from __future__ import annotations

import math

from hypothesis import settings

#: the share of each property's max_examples the fast profile runs
FAST_SHARE = 0.15
settings.register_profile("full", max_examples=100)
settings.register_profile("fast", max_examples=round(100 * FAST_SHARE))
settings.load_profile("fast")  # --hypothesis-profile=full replaces it at configure time


def examples(full: int) -> int:
    """A property's example count in the loaded profile: `full` under "full", its share
    under "fast" (at least 3)."""
    loaded = settings.default
    share = (loaded.max_examples if loaded is not None else 100) / 100
    return full if share >= 1 else max(3, math.ceil(full * share))
