"""ROS 2 nodes of grstab.

The nodes run many small (12 x 12) LAPACK calls per sample: a multi-threaded OpenBLAS spin-waits
for cores that the other nodes keep busy and gets slower by orders of magnitude
(bench/machine.py). One BLAS thread per process unless the user says otherwise; this runs
before numpy is first imported by the node modules.
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
