"""A hand-built twin lab for the scene and renderer tests (made here, not real data)."""

from __future__ import annotations

import numpy as np

from streamplace.twin.plans.grid import FloorPlan
from streamplace.twin.scene.build import plan_from_rects

RES = 0.1


def small_lab(lab: str = "testlab", shift: float = 0.0) -> FloorPlan:
    """A corridor with two two-person offices, a printer area, a toilet, a kitchen and stairs;
    ``shift`` moves the inner walls, as a plan rebuilt from another sequence would."""
    s = shift
    return plan_from_rects(
        lab,
        RES,
        [
            ("CR-A", 0, 0, 24, 2.4),
            ("2PO1-A", 0, 2.4, 5 + s, 7),
            ("2PO2-A", 5 + s, 2.4, 10, 7),
            ("PA-A", 10, 2.4, 14, 6),
            ("TL-A", 14, 2.4, 17, 6.5),
            ("KT-A", 17, 2.4, 21, 6.5),
            ("ST-A", 21, 2.4, 24, 7),
        ],
        [(x, 2.2, x + 1.0, 2.6) for x in (2.0, 7.0, 11.5, 15.0, 18.5, 22.0)],
    )


def corridor_path(plan: FloorPlan) -> np.ndarray:
    """keep_free: the corridor's centre line, 0.6 m wide, and a leg into 2PO1 via its door."""
    keep = np.zeros(plan.shape, bool)
    ys = np.arange(plan.shape[0]) * RES + plan.origin_y + RES / 2
    xs = np.arange(plan.shape[1]) * RES + plan.origin_x + RES / 2
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    keep |= (np.abs(yy - 1.2) < 0.3) & (xx > 0.4) & (xx < 23.6)
    keep |= (np.abs(xx - 2.5) < 0.3) & (yy > 1.0) & (yy < 5.0)
    return keep & plan.free()
