"""``python -m workflows.serve``."""

import sys

from .cli import main

sys.exit(main())
