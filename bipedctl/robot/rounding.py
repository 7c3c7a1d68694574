r"""Undo rounded angles in a URDF: rotations meant to be multiples of π/2.

URDFs exported by hand or by CAD scripts often write π/2 as ``1.5708`` and π as
``3.14159``. The rounding (3.7e-6 and 2.7e-6 rad) tilts a hinge that is meant to
turn about y a few µrad out of the sagittal plane: harmless for the dynamics, but
it couples the contacts' lateral rows, and the frictional plant's solver then
stalls on iCub at ~1e-9 N·s instead of reaching its 1e-12 N·s. With
``snap_angles_rad = ε`` in a spec, every ``rpy`` value within ε of a multiple of π/2
is read as that multiple, and every ``<axis xyz>`` component within ε of 0 or ±1 as
that number, before Pinocchio parses the URDF (:func:`snapped_urdf`).
"""

from __future__ import annotations

import math
import re

_RPY = re.compile(r"""(\brpy\s*=\s*(["']))(.*?)(\2)""")
_AXIS = re.compile(r"""(<axis\b[^>]*?\bxyz\s*=\s*(["']))(.*?)(\2)""")


def snapped_urdf(text: str, tolerance_rad: float) -> tuple[str, int]:
    """``text`` with its rounded rotations made exact, and how many numbers changed."""
    changed = 0

    def snap(value: str, unit: float, targets: range) -> str:
        nonlocal changed
        x = float(value)
        k = round(x / unit)
        exact = k * unit
        if k in targets and x != exact and abs(x - exact) <= tolerance_rad:
            changed += 1
            return repr(exact)
        return value

    def rpy(match: re.Match[str]) -> str:
        numbers = [snap(v, math.pi / 2, range(-4, 5)) for v in match.group(3).split()]
        return match.group(1) + " ".join(numbers) + match.group(4)

    def axis(match: re.Match[str]) -> str:
        numbers = [snap(v, 1.0, range(-1, 2)) for v in match.group(3).split()]
        return match.group(1) + " ".join(numbers) + match.group(4)

    text = _RPY.sub(rpy, text)
    text = _AXIS.sub(axis, text)
    return text, changed
