"""The bench's environment parts: ``env`` (a Gymnasium step against its physics floor) and
``vector_env`` (the native vector environment against ``SyncVectorEnv`` and the batched
physics floor)."""

from __future__ import annotations

import statistics
import time
from typing import Any

import mujoco
import numpy as np

__all__ = ["bench_env", "bench_vector_env"]


def _env_step_us(env, action, n: int) -> float:
    """us a step of ``env`` over n steps from a reset, resetting where an episode ends (as
    training does: a step past an episode's end is not one)."""
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - t0) / n * 1e6


def _mj_step_us(m, d, nsub: int, n: int) -> float:
    """us of ``mj_step(m, d, nsub)``, n times."""
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d, nsub)
    return (time.perf_counter() - t0) / n * 1e6


def _replay_floor_us(sim, n: int) -> float:
    """The same physics work as the episodes just run: a fresh MjData from the last
    episode's initial state, each step's applied forces, the same substeps; n steps, from
    the initial state again where that episode's log ends."""
    m, log = sim.plant.m, sim.log
    d = mujoco.MjData(m)
    rows = len(log.tau)
    nsub = int(round(sim.dt * sim.physics_rate))
    t0 = time.perf_counter()
    for k in range(n):
        if k % rows == 0:
            mujoco.mj_resetData(m, d)
            d.qpos[:3], d.qvel[:3] = sim.q_init, sim.qd0
        d.ctrl[:3] = log.tau[k % rows]
        mujoco.mj_step(m, d, nsub)
    return (time.perf_counter() - t0) / n * 1e6


def _median3(f) -> float:
    return float(statistics.median(f() for _ in range(3)))


def bench_env(steps: int = 3000) -> dict:
    """Environment steps against their physics floor (a raw ``mj_step`` loop of the same model
    at the same substeps, replaying the same states: the episode's own forces from its
    initial state; medians of 3 repeats), for ScaraReach (torque and residual modes; the
    default engine, and ``engine="python"`` beside it) and, when gymnasium's
    MuJoCo environments are installed, Gymnasium's own Reacher-v5; each through
    ``gymnasium.make`` (with its wrappers) and unwrapped. Ratios are per step."""
    try:
        import gymnasium

        from ... import envs  # noqa: F401  (registers the environments)
    except ImportError:
        return {"skipped": "gymnasium not installed (pip install 'scara-mj[rl]')"}

    out: dict[str, Any] = {}
    for mode in ("torque", "residual"):
        env = gymnasium.make("scara_mj/ScaraReach-v0", action_mode=mode)  # engine "auto"
        py = gymnasium.make("scara_mj/ScaraReach-v0", action_mode=mode, engine="python")
        _env_step_us(env, np.zeros(3), 50)  # warm: the compiled step loaded from numba's cache
        wrapped = _median3(lambda env=env: _env_step_us(env, np.zeros(3), steps))
        raw = _median3(lambda env=env: _env_step_us(env.unwrapped, np.zeros(3), steps))
        fl = _median3(lambda env=env: _replay_floor_us(env.unwrapped.sim, steps))
        raw_py = _median3(lambda py=py: _env_step_us(py.unwrapped, np.zeros(3), steps))
        out[f"scara_reach_{mode}"] = {
            "step_us": raw,
            "step_us_make": wrapped,
            "step_us_python_engine": raw_py,
            "physics_floor_us": fl,
            "over_floor": raw / fl,
            "over_floor_make": wrapped / fl,
            "python_engine_over_floor": raw_py / fl,
        }
        env.close()
        py.close()
    try:
        env = gymnasium.make("Reacher-v5")
        wrapped = _median3(lambda: _env_step_us(env, np.zeros(2), steps))
        u: Any = env.unwrapped
        u.reset(seed=0)
        d0 = mujoco.MjData(u.model)
        d0.qpos[:], d0.qvel[:] = u.data.qpos, u.data.qvel  # the same start as the timed episode
        raw = _median3(lambda: _env_step_us(u, np.zeros(2), steps))

        def reacher_floor():
            d = mujoco.MjData(u.model)
            d.qpos[:], d.qvel[:] = d0.qpos, d0.qvel
            return _mj_step_us(u.model, d, u.frame_skip, steps)

        fl = _median3(reacher_floor)
        out["gymnasium_reacher_v5"] = {
            "step_us": raw,
            "step_us_make": wrapped,
            "physics_floor_us": fl,
            "over_floor": raw / fl,
            "over_floor_make": wrapped / fl,
        }
        env.close()
    except Exception as e:  # noqa: BLE001 - gymnasium without its MuJoCo extra
        out["gymnasium_reacher_v5"] = f"not available ({type(e).__name__}: {e})"
    return out


def bench_vector_env(num_envs: int = 64, steps: int = 400) -> dict:
    """``num_envs`` ScaraReach episodes a step: the native vector environment
    (``vector_entry_point``) against Gymnasium's ``SyncVectorEnv`` over the single
    environment, and against the batched physics floor, ``mujoco.batch.Batch.step`` alone
    replaying the episodes' own forces from their initial states on as many threads; torque
    and residual modes, microseconds per vector step over the same ``steps`` steps of the same
    episodes (seed 0, medians of 3). Resets apart: the time of a reset of every
    sub-environment, and the step with it shared over an episode (2000 steps)."""
    try:
        import gymnasium

        from ... import envs  # noqa: F401  (registers the environments)
    except ImportError:
        return {"skipped": "gymnasium not installed (pip install 'scara-mj[rl]')"}
    from mujoco import batch as mjb

    from ...envs.scara import ScaraReachEnv

    episode = int(round(ScaraReachEnv.EPISODE_S * 1000.0))  # control steps (1 kHz, the reach scenario)
    a = np.zeros((num_envs, 3))

    def per_step(env):
        """us a step over steps 2 .. steps + 1 of the seed-0 episodes."""
        env.reset(seed=0)
        env.step(a)
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(a)
        return (time.perf_counter() - t0) / steps * 1e6

    def reset_ms(env):
        t0 = time.perf_counter()
        env.reset(seed=1)
        return (time.perf_counter() - t0) * 1e3

    out: dict[str, Any] = {"num_envs": num_envs, "episode_steps": episode}
    for mode in ("torque", "residual"):
        ve = gymnasium.make_vec(
            "scara_mj/ScaraReach-v0", num_envs=num_envs, vectorization_mode="vector_entry_point", action_mode=mode
        )
        vec = float(statistics.median(per_step(ve) for _ in range(3)))
        u: Any = ve.unwrapped
        u.batch.sync_all()  # the sub-environments' logs as far as they ran (kept lazily)
        sims = [e.sim for e in u.envs]
        taus = np.stack([s.log.tau[: steps + 1] for s in sims], axis=1)
        q_init = [s.q_init.copy() for s in sims]
        nsub = int(round(sims[0].dt * sims[0].physics_rate))
        model, threads = sims[0].plant.m, u.batch.threads
        vec_reset = float(statistics.median(reset_ms(ve) for _ in range(3)))

        def floor(model=model, threads=threads, q_init=q_init, taus=taus, nsub=nsub):
            b = mjb.Batch(model, nsim=num_envs, nthread=threads)
            qpos, ctrl = b.bind("qpos"), b.bind("ctrl")
            for i, q in enumerate(q_init):
                qpos[i, :3] = q
            t0 = time.perf_counter()
            for k in range(steps + 1):
                ctrl[:, :3] = taus[k]
                b.step(nstep=nsub)
            return (time.perf_counter() - t0) / (steps + 1) * 1e6

        fl = float(statistics.median(floor() for _ in range(3)))
        sv = gymnasium.make_vec(
            "scara_mj/ScaraReach-v0", num_envs=num_envs, vectorization_mode="sync", action_mode=mode
        )
        sync = float(statistics.median(per_step(sv) for _ in range(3)))
        sync_reset = float(statistics.median(reset_ms(sv) for _ in range(3)))
        vec_all = vec + 1e3 * vec_reset / episode
        sync_all = sync + 1e3 * sync_reset / episode
        out[mode] = {
            "vector_us_per_step": vec,
            "sync_vector_env_us_per_step": sync,
            "batch_physics_floor_us_per_step": fl,
            "vector_over_sync_speedup": sync / vec,
            "vector_over_floor": vec / fl,
            "vector_reset_all_ms": vec_reset,
            "sync_reset_all_ms": sync_reset,
            "vector_us_per_step_with_resets": vec_all,
            "sync_us_per_step_with_resets": sync_all,
            "with_resets_speedup": sync_all / vec_all,
            "with_resets_over_floor": vec_all / fl,
            "state_storage": u.batch.state_storage,
            "threads": threads,
        }
        ve.close()
        sv.close()
    return out
