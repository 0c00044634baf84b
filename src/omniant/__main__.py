"""``python -m omniant``: the ``omniant`` command (how ``omniant launch`` starts its node processes)."""

import sys

from omniant.cli import main

sys.exit(main())
