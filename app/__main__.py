"""``python -m app ...``: the same as the ``raycast`` script."""
import sys

from .cli import main

sys.exit(main())
