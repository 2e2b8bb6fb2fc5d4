"""``python -m robolang.server``: run a compute server (same as ``robolang serve``).

The zygote is forked first, before this process imports numpy and asyncio, so that the
engine's imports in the zygote overlap with the server's own and the zygote skips an
interpreter start (docs/performance.md, start-up); a usage error or a failed bind ends the
server, and the zygote with it (its control socket closes).
"""

import sys

if __name__ == "__main__":
    zygote = None
    if not {"-h", "--help"} & set(sys.argv[1:]):
        from .launch import fork_zygote
        try:
            zygote = fork_zygote()      # one thread, no numpy yet: a fork is safe here
        except (OSError, RuntimeError):
            zygote = None       # the server launches it itself (and reports why not)
    from .cli import main
    sys.exit(main(zygote=zygote))
