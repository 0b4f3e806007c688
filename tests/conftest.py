"""Suite-wide settings: Hypothesis draws the same examples on every run.

A fresh clone has no Hypothesis example database, so with random seeds every CI run explored
new examples and a rare case could fail one run and pass the next (two such cases in a dozen
fresh-clone runs, each a real issue since fixed and kept as an ``@example``). ``make test`` is
deterministic (profile ``ci``: derandomized, no per-example deadline, which is a timing
assertion); ``DDPMI_HYPOTHESIS=explore make test`` draws fresh random examples to look for new
cases.
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", derandomize=False, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("DDPMI_HYPOTHESIS", "ci"))
