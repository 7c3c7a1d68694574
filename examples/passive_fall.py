"""Passive fall onto the swing foot: energy before and after one plastic double impact.

The seed robot starts at rest on its left foot, unactuated, with the right foot
a few centimetres up. It falls; when the right foot's height crosses zero the
double-impact map stops both feet. Energy is conserved while falling and lost
at the impact, and the script prints both.

Run: ``python examples/passive_fall.py [--headless] [--plot energy.png]``.
"""

from __future__ import annotations

import argparse

import numpy as np

import bipedctl as bc
from bipedctl.plant import DEFAULT_PLANT_DT_S, IdealPlant


def main(argv: list[str] | None = None) -> int:
    """Simulate the fall, print the energy balance, optionally plot it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--headless", action="store_true", help="never open a window")
    parser.add_argument("--plot", metavar="FILE", help="save energy vs time to FILE")
    args = parser.parse_args(argv)

    robot = bc.load_robot("five_link")
    plant = IdealPlant(robot)
    coords = bc.StanceCoordinates(robot, stance="left")
    theta_0 = np.array([0.055, -0.4755, 0.0, -0.1291, -0.60])  # right knee bent: foot up
    q, v = coords.to_generalized(theta_0, np.zeros(5))
    plant.hold(q, ["left"])
    tau = np.zeros(robot.model.nv)
    times, energies = [0.0], [sum(plant.energy(q, v))]
    t = 0.0
    while True:
        q_next, v_next = plant.step(q, v, tau, DEFAULT_PLANT_DT_S)
        height = plant.foot_state(q_next, v_next, "right")[0][1]
        if height <= 0.0 or t > 2.0:
            break
        q, v, t = q_next, v_next, t + DEFAULT_PLANT_DT_S
        times.append(t)
        energies.append(sum(plant.energy(q, v)))
    if t > 2.0:
        print("the swing foot did not touch down within 2 s")
        return 1
    kinetic_before, potential = plant.energy(q, v)
    v_plus, impulses = plant.impact(q, v)
    kinetic_after, _ = plant.energy(q, v_plus)
    print(
        f"fall: {t:.4f} s; total energy drift while falling "
        f"{(energies[-1] - energies[0]) / abs(energies[0]):+.2e} (relative)"
    )
    print(f"touchdown: right foot height {plant.foot_state(q, v, 'right')[0][1] * 1e3:.3f} mm")
    print(
        f"kinetic energy before impact {kinetic_before:.4f} J, after {kinetic_after:.4f} J "
        f"(lost {kinetic_before - kinetic_after:.4f} J); potential {potential:.4f} J"
    )
    for side, impulse in zip(("left", "right"), impulses, strict=True):
        print(f"{side:>5} foot impulse: x {impulse[0]:+.4f} N·s, z {impulse[1]:+.4f} N·s")
    if args.plot or not args.headless:
        import matplotlib

        if args.headless or args.plot:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3))
        ax.plot(times, energies)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("total energy [J]")
        ax.set_title("passive fall (before the impact)")
        fig.tight_layout()
        if args.plot:
            fig.savefig(args.plot)
        else:
            plt.show()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
