"""``python -m sizingwb mesh ...``: the batch command line (see sizingwb.cli)."""

import sys

from .cli import main

sys.exit(main())
