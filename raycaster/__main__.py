"""``python -m raycaster``: the headless commands (``render``, ``info``, ``bench``).

Ctrl-C ends it with exit status 130 and the one line ``raycast: interrupted``, as the
``raycast`` script does (``raycaster.interrupts``).
"""
import sys

from .interrupts import ending, exit_interrupted, install

if __name__ == "__main__":  # not when a worker process of `raycast batch --workers` imports it again
    install()
    try:
        from .cli import run

        status = run(sys.argv[1:])
        ending(status)
    except KeyboardInterrupt:
        exit_interrupted()
    sys.exit(status)
