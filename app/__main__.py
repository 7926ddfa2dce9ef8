"""``python -m app [INPUT] [options]``: the viewer, as ``raycast view``."""
import sys

from .viewer import main

sys.exit(main())
