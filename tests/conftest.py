"""Shared pytest fixtures of the grstab suite."""
import os
import pathlib
import sys

# One BLAS thread, as the nodes and the CLI run (gr_monitor/__init__.py, grstab/cli): the suite's
# small matrices gain nothing from threads, and on a loaded 2-core machine threaded BLAS made a
# single mu margin take 15-36 s instead of 0.4 s. Set before anything imports numpy.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
