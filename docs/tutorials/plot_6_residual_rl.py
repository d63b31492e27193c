"""
A short residual-RL run on the environment
==========================================

``ScaraReach-v0`` in ``residual`` mode: the action is added to the built-in SDRE's force, so a
zero action is already a good policy. A tiny random search over a linear residual policy
(a = W obs, a few hundred episodes would be a real run; here 6 iterations of 4 episodes of
0.25 s at a 200 Hz control rate, to stay under a minute) shows the loop: reset with a seed,
step, sum the reward. The point is the interface, not the result.
"""

# %%
import gymnasium
import numpy as np

import scara_mj.envs  # noqa: F401  (registers the environments)

env = gymnasium.make("scara_mj/ScaraReach-v0", action_mode="residual", control_rate=200.0)
print(env.action_space, env.observation_space)


def episode_return(W, seed, steps=50):
    obs, _ = env.reset(seed=seed)
    total = 0.0
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(np.clip(W @ obs, -1.0, 1.0))
        total += reward
        if terminated or truncated:
            break
    return total


rng = np.random.default_rng(0)
W = np.zeros((3, 12))
seeds = [0, 1, 2, 3]
best = np.mean([episode_return(W, s) for s in seeds])
history = [best]
print(f"zero residual (plain SDRE): mean return {best:.4f}")
for it in range(6):
    candidate = W + 0.02 * rng.normal(size=W.shape)
    score = np.mean([episode_return(candidate, s) for s in seeds])
    if score > best:
        W, best = candidate, score
    history.append(best)
    print(f"iteration {it + 1}: candidate {score:.4f}, best {best:.4f}")
env.close()

# %%
import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(6, 3))
ax.plot(history, "o-")
ax.set_xlabel("iteration")
ax.set_ylabel("mean return (4 seeds)")
ax.set_title("random search over a linear residual on SDRE")
fig.tight_layout()
