"""What an environment's ``info`` says of physics: the run's verdict, each step's contact margins.

The verdict comes from the run's :class:`~bipedctl.outputs.summary.Summary`, read
here and only here, so that a change of the summary's verdict fields changes
``info`` in one place. The margins of a step come from the plant's contact report.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from bipedctl.outputs.summary import Summary
from bipedctl.plant.interface import ContactReport, ContactStatus


def plan_verdict(summary: Summary) -> dict[str, Any]:
    """The run's verdict in its three parts, why not, and how close it came.

    Returns:
        ``verdict`` (the summary's line), ``physically_valid`` (physics respected and
        plan held), ``physics_respected``, ``plan_held``, ``validity_reasons`` (one
        line per failed check) and ``margins``: ``friction_use``, ``cop_margin_m``,
        ``torque_margin_Nm``, ``min_normal_force_N`` (None where the run had no such
        sample; the whole dict None for a format-1 summary).
    """
    margins = summary.margins
    return {
        "verdict": summary.verdict,
        "physically_valid": summary.physically_valid,
        "physics_respected": summary.physics_respected,
        "plan_held": summary.plan_held,
        "validity_reasons": list(summary.validity_reasons),
        "margins": None if margins is None else asdict(margins),
    }


def is_valid(summary: Summary) -> bool:
    """Whether the run is physically valid (the reward's ``invalid`` term)."""
    return summary.physically_valid


def contact_margins(report: ContactReport, friction_coefficient: float) -> dict[str, float]:
    """The contact margins of one plant step, over the loaded contact points.

    Returns:
        ``min_normal_force_N``: the least normal force of a loaded point (0 with none
        loaded); ``friction_use``: the largest |F_x| / (μ F_z) of a loaded point (1:
        on the cone's edge; 0 with none loaded); ``loaded_points`` and
        ``slipping_points``: counts.
    """
    status = report.point_status
    loaded = status != ContactStatus.OPEN
    forces = report.point_forces_N[loaded]
    normal = forces[:, 1]
    use = np.abs(forces[:, 0]) / (friction_coefficient * np.maximum(normal, 1e-12))
    return {
        "min_normal_force_N": float(normal.min()) if len(normal) else 0.0,
        "friction_use": float(use.max()) if len(use) else 0.0,
        "loaded_points": int(loaded.sum()),
        "slipping_points": int((status == ContactStatus.SLIP).sum()),
    }
