"""What every report writes: summary statistics over runs and CSV files."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

__all__ = ["stats", "write_csv"]


def stats(values) -> tuple[float, float]:
    """Mean and sd of the finite values (NaN, NaN if none)."""
    a = np.array(values, dtype=float)
    a = a[np.isfinite(a)]
    return (float(a.mean()), float(a.std())) if a.size else (float("nan"), float("nan"))


def write_csv(path: Path, header: list[str], rows: list[list]) -> Path:
    """A CSV file of a header and rows."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return path
