"""The mpirun command line for N local ranks (tools and tests; users call mpirun themselves).

--allow-run-as-root when root, --oversubscribe when N exceeds the cores (as scripts/run).
"""
import os


def mpirun_command(n):
    cmd = ["mpirun"]
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    if n > (os.cpu_count() or 1):
        cmd.append("--oversubscribe")
    return cmd + ["-n", str(n)]
