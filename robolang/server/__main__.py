"""``python -m robolang.server``: run a compute server (same as ``robolang serve``).

:func:`robolang.server.launch.run_server`: the zygote is forked first, before this process
imports numpy and asyncio, so that the engine's imports in the zygote overlap with the
server's own and the zygote skips an interpreter start (docs/performance.md, start-up).
"""

import sys

if __name__ == "__main__":
    from .launch import run_server
    sys.exit(run_server(sys.argv[1:]))
