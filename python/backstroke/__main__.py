"""``python -m backstroke``: the ``backstroke`` command."""

import sys

from .cli import main

sys.exit(main())
