"""``python -m app ...``: the same as the ``raycast`` script."""
import sys

from .cli import main

if __name__ == "__main__":  # not when a worker process of `raycast batch --workers` imports it again
    sys.exit(main())
