"""Sections run in a child process under an address-space limit, their rows coming
back as JSON."""
from __future__ import annotations

import json
import os
import subprocess
import sys

from .config import Skipped

#: address-space limit of the sections run in a child process: a section that would
#: take more fails with MemoryError there instead of pushing a shared machine into
#: its out-of-memory killer
CHILD_MEMORY_GB = 8


def rows_in_child(module: str, call: str, limit_gb: float = CHILD_MEMORY_GB) -> list[dict]:
    """``<module>.<call>`` evaluated in a child Python process under an address-space
    limit (``module`` a dotted name such as ``raycaster.tools.bench.accel``, ``call``
    an expression such as ``bench_rows(True)``); its list of row dicts comes back as
    JSON. Raises Skipped when the module or function is missing and RuntimeError when
    the child fails."""
    code = (
        "import json, sys\n"
        "try:\n"
        f"    import {module} as m\n"
        "except ModuleNotFoundError as exc:\n"
        "    print(json.dumps({'missing': str(exc)})); sys.exit(0)\n"
        f"fn = getattr(m, {call.split('(')[0]!r}, None)\n"
        "if fn is None:\n"
        f"    print(json.dumps({{'missing': '{module} has no {call.split('(')[0]}()'}})); sys.exit(0)\n"
        f"rows = m.{call}\n"
        "print(json.dumps({'rows': rows}, default=lambda o: o.item() if hasattr(o, 'item') else str(o)))\n"
    )

    def limit():  # in the child, before it runs
        import resource

        cap = int(limit_gb * 2 ** 30)
        # Under a tighter limit already (ulimit -v): keep that one; a limit cannot be raised past the hard one.
        cap = min([cap] + [v for v in resource.getrlimit(resource.RLIMIT_AS) if v != resource.RLIM_INFINITY])
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          preexec_fn=limit if os.name == "posix" else None)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise RuntimeError(f"{module}.{call} failed in its child process (exit {proc.returncode}, "
                           f"address space limited to {limit_gb:g} GB): {tail}")
    answer = json.loads(proc.stdout.strip().splitlines()[-1])
    if "missing" in answer:
        raise Skipped(f"not available: {answer['missing']}")
    return answer["rows"]
