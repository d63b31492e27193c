#!/usr/bin/env python3
"""Learn a residual on SDRE for the pick-and-place with a payload the model does not know.

    pip install 'scara-mj[rl]' stable-baselines3      # and torch (CPU is enough)
    python scripts/train_residual_sb3.py [--timesteps 100000] [--out renders/rl] [--seed 0]

The environment is ``scara_mj/ScaraPickPlace-v0`` on the shipped scenario
``pick_and_place_unknown_payload`` (three 0.15 kg boxes the controller's model does not know,
SDRE at 100 Hz), action mode ``residual`` (a policy output of 0 is plain SDRE). PPO
(stable-baselines3, default hyper-parameters but the rollout length) learns the residual;
the script writes the learning curve (episode return against timesteps) as CSV and PNG, and
compares the trained policy with plain SDRE on three evaluation seeds: the return, the RMS
and max tool-tracking error and the placement errors. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium
import numpy as np

import scara_mj.envs  # noqa: F401  (registers the environments)

ENV_ID, SCENARIO = "scara_mj/ScaraPickPlace-v0", "pick_and_place_unknown_payload"


def make_env():
    return gymnasium.make(ENV_ID, scenario=SCENARIO, action_mode="residual")


def evaluate(policy, seed: int) -> dict:
    """One episode; ``policy(obs) -> action``. Tracking error: tool against the plan's tool."""
    env = make_env()
    obs, _ = env.reset(seed=seed)
    ret, errs = 0.0, []
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        ret += r
        errs.append(float(np.linalg.norm(obs[6:9] - obs[9:12])))
        if term or trunc:
            break
    env.close()
    objs = info.get("objects", [])
    return {
        "return": ret,
        "rms_tool_error_mm": 1e3 * float(np.sqrt(np.mean(np.square(errs)))),
        "max_tool_error_mm": 1e3 * max(errs),
        "placement_error_mm": [1e3 * o["placement_error_m"] for o in objs],
        "placed": sum(o["placed"] for o in objs),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timesteps", type=int, default=100_000, help="PPO training steps (default 100000)")
    ap.add_argument("--out", default="renders/rl", help="folder for the curve, the figure and results.json")
    ap.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    ap.add_argument("--log-std-init", type=float, default=-2.0, help="initial log std of the policy (default -2)")
    args = ap.parse_args()
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = Monitor(make_env(), str(out / "monitor"))
    # Exploration starts small (std e^-2 = 0.14 of the residual range): with SB3's default
    # std of 1 the first rollouts knock the tool off every grasp.
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=1536,
        batch_size=256,
        seed=args.seed,
        verbose=0,
        policy_kwargs={"log_std_init": args.log_std_init},
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    train_s = time.perf_counter() - t0
    rets = env.get_episode_rewards()
    lens = np.cumsum(env.get_episode_lengths())
    np.savetxt(
        out / "learning_curve.csv",
        np.column_stack([lens, rets]),
        delimiter=",",
        header="timesteps,episode_return",
        comments="",
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sdre = [evaluate(lambda o: np.zeros(3), s) for s in (101, 102, 103)]
    learned = [evaluate(lambda o: model.predict(o, deterministic=True)[0], s) for s in (101, 102, 103)]
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    ax.plot(lens, rets, ".-", lw=1, ms=3, label="PPO residual (training episodes)")
    ax.axhline(np.mean([r["return"] for r in sdre]), color="k", ls="--", label="plain SDRE (evaluation)")
    ax.set_xlabel("timesteps")
    ax.set_ylabel("episode return")
    ax.set_title("Residual on SDRE, unknown 0.15 kg payloads (ScaraPickPlace-v0)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=120)
    res = {
        "timesteps": args.timesteps,
        "train_wall_s": train_s,
        "episodes": len(rets),
        "log_std_init": args.log_std_init,
        "plain_sdre": sdre,
        "learned_residual": learned,
    }
    (out / "results.json").write_text(json.dumps(res, indent=2))
    for name, rows in (("plain SDRE", sdre), ("learned residual", learned)):
        print(
            f"{name:<18} return {np.mean([r['return'] for r in rows]):8.3f}  RMS tool error "
            f"{np.mean([r['rms_tool_error_mm'] for r in rows]):6.3f} mm  "
            f"max {np.mean([r['max_tool_error_mm'] for r in rows]):6.3f} mm"
            f"  placed {np.mean([r['placed'] for r in rows]):.1f}/3  placement error "
            f"{np.mean([np.mean(r['placement_error_mm']) for r in rows]):.3f} mm"
        )
    print(f"trained {args.timesteps} steps ({len(rets)} episodes) in {train_s:.0f} s; wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
