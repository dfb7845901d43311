"""The shelled-microbubble mechanics workbench."""

import os

# One BLAS thread per process (set before numpy or PETSc load OpenBLAS). The dense kernels here are MUMPS's
# small fronts: on the headline collapse a second thread doubled the CPU time (half of it spinning in the
# kernel) for no gain in wall time, and under mpirun every rank's threads would compete for the same cores.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")
