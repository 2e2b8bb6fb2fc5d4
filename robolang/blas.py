"""One BLAS thread for robolang's own processes.

numpy's OpenBLAS starts a pool of worker threads when numpy is imported, one per core,
and they spin waiting for work before they sleep: about 100 ms of CPU per import on the
project's 2-core machine (``python -c "import numpy, pinocchio"``: 0.27 s of user time
against 0.17 s with one thread, the same wall time). A cold ``robolang run`` imports numpy
in three processes at once (the command, the embedded compute server and its zygote —
which has always been started with one thread, ``robolang.server.launch``), so the other
two processes' spins took the cores the start-up needs (docs/performance.md, "Start-up").
robolang has no BLAS operation large enough to gain from threads — its batched work is
elementwise numpy and Pinocchio; its matrix products are of 3×3 to 10×10 matrices, which
OpenBLAS computes on one thread whatever the setting.

It is a setting of the whole process (and the children it starts), so the library never
makes it on import: the ``robolang`` command and ``python -m robolang.server`` call
:func:`single_threaded_blas` before numpy is imported. A value the user set is kept.
"""

from __future__ import annotations

import os

#: The variable OpenBLAS (numpy's wheels) reads when it is loaded.
VARIABLES = ("OPENBLAS_NUM_THREADS",)


def single_threaded_blas() -> bool:
    """Ask for one BLAS thread unless the user chose a number; True if it was set.

    Takes effect only when numpy is imported afterwards (OpenBLAS reads it when loaded).
    """
    done = False
    for name in VARIABLES:
        if name not in os.environ:
            os.environ[name] = "1"
            done = True
    return done
