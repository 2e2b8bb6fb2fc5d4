"""``python -m robolang.server``: run a compute server (same as ``robolang serve``)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
