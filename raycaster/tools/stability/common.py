"""What every stability check shares: the row it reports and the limits it judges by."""
from __future__ import annotations

EPS64 = 2.0 ** -53
#: a disagreeing ray must pass within this many float32 roundings of its
#: coordinates, U32·(|eye| + t), of an edge or silhouette (reference.lateral_distance)
LATERAL_LIMIT = 1.0


def row(test: str, rays: int, failures: int, worst_error: float) -> dict:
    """One line of the report."""
    return {"test": test, "rays": int(rays), "failures": int(failures), "worst_error": float(worst_error)}
