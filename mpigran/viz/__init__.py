"""Pictures of a run: particle plots and movies (matplotlib), ParaView script, end-of-run summary.

Serial, rank 0 / after the run: reads snapshots through ``io.reader`` only.
"""
