"""Optional matplotlib: scenes still run without it and say that plots were skipped."""
from __future__ import annotations


def pyplot():
    """Return matplotlib.pyplot with a headless backend, or None if matplotlib is absent."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        return plt
    except ImportError:
        return None


def write_csv(path, header, rows):
    import csv
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
