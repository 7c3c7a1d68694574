"""Train a linear residual policy on ANFTSM by augmented random search, on the sweep's Dask cluster.

The environment is the paper's scenario (one step, cargo, push) on the physical
floor, its mass/inertia scale, payload and push drawn at every reset from the
``paper-robustness-floor`` sweep's table (the paper's robustness range). The
policy adds a residual of at most ``--scale`` N·m per joint to ANFTSM's Tθ, through
the feasibility layer. Each iteration runs 2 × ``--directions`` episodes on a
Dask LocalCluster (the sweeps' own, ``bipedctl.sweeps.runner.local_cluster``),
shows a progress bar, and the script writes the policy file, a learning-curve
figure and the curve's numbers. The reward (docs/learning.md):

    r = −w_tracking ‖θ − θ_d‖² T_c − w_fall [fell] − w_invalid [not physically valid]

Run: ``python examples/train_residual.py --iterations 60 --out runs/residual``, then
``bipedctl run paper-physical --controller policy:runs/residual/policy.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bipedctl.controllers.policy import Policy
from bipedctl.envs import EnvOptions, RewardWeights
from bipedctl.envs.ars import ARS, ARSSettings
from bipedctl.envs.rollouts import environment, rollout

#: The environment the policy is trained in (and the policy file records).
OPTIONS = EnvOptions(
    scenario="paper",
    randomization="paper-robustness-floor",
    residual_scale_Nm=10.0,
    reward=RewardWeights(alive=0.0, tracking=1000.0, fall=20.0, invalid=20.0),
)


def main() -> None:
    """Parse the arguments, train, write the policy, the curve and the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=60)
    parser.add_argument("--directions", type=int, default=8)
    parser.add_argument("--top", type=int, default=4)
    parser.add_argument("--step-size", type=float, default=0.02)
    parser.add_argument("--noise", type=float, default=0.03)
    parser.add_argument("--scale", type=float, default=OPTIONS.residual_scale_Nm)
    parser.add_argument("--workers", type=int, help="local worker processes (default: cores)")
    parser.add_argument("--seed", type=int, default=1, help="seed of directions and draws")
    parser.add_argument("--out", type=Path, default=Path("runs/residual"))
    args = parser.parse_args()

    from dask.distributed import Client

    from bipedctl.sweeps.runner import local_cluster

    options = EnvOptions(**{**vars(OPTIONS), "residual_scale_Nm": args.scale}).to_mapping()
    env = environment(options)
    settings = ARSSettings(args.directions, args.top, args.step_size, args.noise)
    ars = ARS((5, len(env.feature_names)), settings, seed=args.seed)
    draws = np.random.default_rng([args.seed, 1])
    args.out.mkdir(parents=True, exist_ok=True)
    curve: list[dict[str, float]] = []
    started = time.perf_counter()
    with local_cluster(args.workers) as cluster, Client(cluster) as client:
        bar = tqdm(range(args.iterations), desc="ARS", unit="iteration")
        for iteration in bar:
            mean, std = ars.normalisation()
            deltas = ars.directions()
            seeds = draws.integers(2**31, size=settings.directions)
            candidates = ars.candidates(deltas)
            pair_seeds = [int(seed) for seed in seeds for _ in (1, -1)]  # a pair: one draw
            futures = client.map(rollout, [options] * len(candidates), candidates,
                                 [mean] * len(candidates), [std] * len(candidates),
                                 pair_seeds, pure=False)  # fmt: skip
            results = client.gather(futures)
            returns = np.array([r.episode_return for r in results])
            ars.update(deltas, returns)
            for r in results:
                ars.stats.merge(r.feature_count, r.feature_sum, r.feature_squares)
            success = float(np.mean([r.success for r in results]))
            ise = float(np.mean([r.ise for r in results]))
            curve.append({"iteration": iteration, "rollouts": (iteration + 1) * len(results),
                          "wall_s": time.perf_counter() - started,
                          "mean_return": float(returns.mean()),
                          "best_return": float(returns.max()), "success": success,
                          "ise": ise})  # fmt: skip
            bar.set_postfix(ret=f"{returns.mean():.2f}", success=f"{success:.2f}", ise=f"{ise:.4f}")
    wall_s = time.perf_counter() - started
    mean, std = ars.normalisation()
    name, params = env.law(env.base)
    policy = Policy(
        ars.weights, mean, std, env.residual_scale_Nm, law=name, law_params=params,
        features=env.feature_names, env=options,
        training={"method": "ARS V2-t (Mania, Guy & Recht 2018)", **vars(settings),
                  "iterations": args.iterations, "rollouts": len(curve) * 2 * args.directions,
                  "wall_time_s": round(wall_s, 1), "seed": args.seed},
    )  # fmt: skip
    path = policy.save(args.out / "policy.json")
    (args.out / "curve.json").write_text(json.dumps(curve, indent=1) + "\n")
    figure = learning_curve(curve)
    figure.savefig(args.out / "learning_curve.png", dpi=100)
    print(f"wrote {path} ({len(curve) * 2 * args.directions} rollouts in {wall_s:.0f} s),"
          f" {args.out / 'learning_curve.png'}")  # fmt: skip


def learning_curve(curve: list[dict[str, float]]) -> object:
    """The mean return and the success rate of each iteration's rollouts."""
    from matplotlib.figure import Figure

    rollouts = [c["rollouts"] for c in curve]
    figure = Figure(figsize=(7.0, 4.5))
    top, bottom = figure.subplots(2, 1, sharex=True)
    top.plot(rollouts, [c["mean_return"] for c in curve], label="mean of the iteration")
    top.plot(rollouts, [c["best_return"] for c in curve], ":", label="best")
    top.set_ylabel("episode return")
    top.legend()
    top.grid(alpha=0.3)
    bottom.plot(rollouts, [c["success"] for c in curve], color="C2")
    bottom.set_ylabel("success (walked, valid)")
    bottom.set_xlabel("rollouts")
    bottom.set_ylim(-0.05, 1.05)
    bottom.grid(alpha=0.3)
    figure.suptitle("ARS residual on ANFTSM, paper on the physical floor (randomised)")
    return figure


if __name__ == "__main__":  # the cluster's workers import this script
    main()
