"""``python -m famc.conformance``: the conformance runner (see :mod:`famc.conformance.runner`)."""
from __future__ import annotations

import sys

from famc.conformance.runner import main

sys.exit(main())
