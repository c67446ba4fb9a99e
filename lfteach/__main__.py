"""``python -m lfteach``: the same as the ``lfteach`` command."""

import sys

from lfteach.cli import main

sys.exit(main())
