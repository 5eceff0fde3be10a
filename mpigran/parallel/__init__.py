"""All MPI layout and communication (architecture floor 2).

context (ParallelContext), decomposition (RCB), exchange (Halo: ghosts,
refresh, migrate), reductions (Reducer, diagnostics, gather_by_id), errors
(abort_on_error, run_guarded). Import submodules explicitly; importing this
package does not import mpi4py.
"""
