"""The test tiers. `make test` is the fast tier: every behaviour, small fuzzing profile, no test
over a few seconds; `make test-all` adds the `slow` and `accuracy` markers' tests and the full
fuzzing profile (`--hypothesis-profile=full`).

Hypothesis profiles: "fast" (the default) runs FAST_SHARE of each property's examples, "full"
all of them; the pinned @example cases run in both.
"""

from __future__ import annotations

import math

from hypothesis import settings

#: a profile's max_examples when a property sets none (Hypothesis' own default); a property's
#: explicit count is scaled by the loaded profile's share of it
FULL_EXAMPLES = 100
#: the share of each property's max_examples the fast profile runs
FAST_SHARE = 0.15
settings.register_profile("full", max_examples=FULL_EXAMPLES)
settings.register_profile("fast", max_examples=round(FULL_EXAMPLES * FAST_SHARE))
settings.load_profile("fast")  # --hypothesis-profile=full replaces it at configure time


def examples(full: int) -> int:
    """A property's example count in the loaded profile: `full` under "full", its share
    under "fast" (at least 3)."""
    loaded = settings.default
    share = (loaded.max_examples if loaded is not None else FULL_EXAMPLES) / FULL_EXAMPLES
    return full if share >= 1 else max(3, math.ceil(full * share))
