"""The ``raycast`` console script: ``view`` is handled here (it needs the GL stack);
``raycast`` with no arguments opens the viewer on the default scene too; every other
subcommand goes to ``raycaster.cli``, which never imports a window."""
from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] == "view":
        from .viewer import main as view_main

        return view_main(argv[1:])
    from raycaster.cli import main as core_main

    return core_main(argv)


if __name__ == "__main__":
    sys.exit(main())
