"""``python -m raycaster``: the headless commands (``render``, ``info``, ``bench``).

Ctrl-C ends it with exit status 130 and the one line ``raycast: interrupted``, as the
``raycast`` script does (see ``app.cli``): at once, the temporaries of files being
written removed, the old files intact. The handler is installed when this module
starts, after ``raycaster`` itself has been imported (Python imports the package
before running ``__main__``).
"""
import os
import signal
import sys


def _exit_interrupted(signum=None, frame=None) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    images = sys.modules.get("raycaster.images")
    remove = getattr(images, "remove_temporaries", None)
    if remove is not None:
        remove()
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        pass
    try:
        os.write(2, b"raycast: interrupted\n")
    except OSError:
        pass
    os._exit(130)


signal.signal(signal.SIGINT, _exit_interrupted)
try:
    from .cli import run

    status = run(sys.argv[1:])
except KeyboardInterrupt:
    _exit_interrupted()
sys.exit(status)
