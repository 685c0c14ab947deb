"""Distributed runs under ``mpirun`` (docs/scaling.md): the rank protocol and the driver.

``run.run_distributed`` runs a scenario on every rank of ``MPI.COMM_WORLD`` with the
PETSc backend (``solve/petsc.py``); ``ranks`` holds the control channel that turns a
failure on any rank into one line from rank 0 and an exit of every rank.
"""
