#!/usr/bin/env python3
"""Vectorised numpy baseline of the case-1 environment (no shield), for timing against the
Rust batched simulator.

Set up and run (from the repo root; numpy is the only dependency):

    python3 -m venv /tmp/npbench && /tmp/npbench/bin/pip install numpy
    /tmp/npbench/bin/python bench/numpy_env.py                        # N = 1, 64, 4096, 65536
    /tmp/npbench/bin/python bench/numpy_env.py --envs 4096 --steps 600 --json /tmp/np.json
    /tmp/npbench/bin/python bench/numpy_env.py --check                # self-tests, then exit

The environment (N independent copies, float64 state, one `step` advances all of them):

  * Agent: single integrator in the plane, x_{t+1} = x_t + u_t + d_t, where u_t is the
    policy's action clipped to the disc |u| <= U_MAX = 0.2 and d_t is a disturbance uniform in
    the disc |d| <= D_MAX = 0.04 (radius r*sqrt(U), angle 2*pi*U').
  * Policy `random`: actions uniform in the disc of radius 0.2 (same sampling as d).
  * Two targets ("chargers"), discs of radius 0.5, in `shuttle` motion at 0.03 m/step:
    charger1 between (1, 1.5) and (9, 1.5), charger2 between (8.5, 9) and (8.5, 1), each
    starting at its first point. Position at step t: L = |b - a|, s = (speed*t) mod 2L,
    p(t) = a + (b - a)/L * (s if s <= L else 2L - s); velocity v(t) = p(t+1) - p(t).
    The motion restarts with the episode (it is a function of the episode step t).
  * Goal disc centre (2, 8), radius 1. Reward for the step t -> t+1, on x_{t+1}:
    +1 inside the goal disc, else -0.01 * (distance to the goal disc).
  * Observation (N, 11): x, y, then per charger x, y, vx, vy, then (H - t)/H, H = 300.
  * Episodes are H = 300 steps. The STL monitor's signals are the charger memberships
    m_k(t) = 0.5 - |x_t - c_k(t)| (>= 0 inside); each env keeps the trace of the current
    episode, t = 0..300, in an (N, 301, 2) buffer. When an episode ends its task
    G[0,210] F[0,90] (charger1 | charger2) is decided (Boolean semantics, at t = 0).
  * Autoreset is immediate ("same step"): the step that takes an env to t = H returns the
    reward of that last transition and done = True, but the observation it returns is
    already the first observation of the next episode (new start drawn uniformly in the
    disc of radius 3 around charger1's start (1, 1.5), t = 0, trace restarted at m(0)).

Every step does all of the work of the real environment: policy sampling, action clipping,
disturbance sampling, target motion (positions and velocities evaluated per env from its own
step counter, as a simulator whose envs may be out of phase must), reward, writing the
observation and recording the trace; the STL decision runs once per finished episode, on the
finished envs only. Timed: the step loop only (`time.perf_counter`), not the first reset nor
the allocation of the buffers. Randomness: one `numpy.random.default_rng(seed)` per run (per
N), so runs are reproducible but different N see different random streams.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

import numpy as np

# ---------------------------------------------------------------------------------------------
# Case-1 constants
# ---------------------------------------------------------------------------------------------

U_MAX = 0.2  # |u| <= U_MAX: actions are clipped to this disc
D_MAX = 0.04  # |d| <= D_MAX: disturbance disc
POLICY_RADIUS = 0.2  # the random policy samples actions in this disc
HORIZON = 300  # steps per episode; the trace holds t = 0..HORIZON
START_CENTRE = np.array([1.0, 1.5])  # agent starts are uniform in this disc ...
START_RADIUS = 3.0  # ... of this radius (charger1's start)
GOAL_CENTRE = np.array([2.0, 8.0])
GOAL_RADIUS = 1.0
CHARGER_RADIUS = 0.5
CHARGER_SPEED = 0.03  # m/step, both chargers
# Shuttle end points, shape (2 chargers, 2 points, 2 coords): charger k starts at A[k], heads
# to B[k], and back.
SHUTTLE_A = np.array([[1.0, 1.5], [8.5, 9.0]])
SHUTTLE_B = np.array([[9.0, 1.5], [8.5, 1.0]])
SHUTTLE_L = np.linalg.norm(SHUTTLE_B - SHUTTLE_A, axis=1)  # (2,) leg lengths
SHUTTLE_DIR = (SHUTTLE_B - SHUTTLE_A) / SHUTTLE_L[:, None]  # (2, 2) unit directions

# The task G[A,B] F[C,D] (charger1 | charger2).
TASK = "G[0,210] F[0,90] (charger1 | charger2)"
G_LO, G_HI, F_LO, F_HI = 0, 210, 0, 90
assert G_HI + F_HI <= HORIZON  # the whole task is decided on one episode's trace

OBS_DIM = 11


# ---------------------------------------------------------------------------------------------
# Pieces
# ---------------------------------------------------------------------------------------------


def sample_disc(rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
    """n points uniform in the disc of `radius` around 0: r = radius*sqrt(U), angle 2*pi*U'."""
    uv = rng.random((n, 2))
    r = radius * np.sqrt(uv[:, 0])
    a = (2.0 * np.pi) * uv[:, 1]
    return np.stack((r * np.cos(a), r * np.sin(a)), axis=1)


def clip_disc(u: np.ndarray, radius: float) -> np.ndarray:
    """Rows of u scaled back onto the disc |u| <= radius (rows inside are unchanged)."""
    norm = np.sqrt(np.einsum("ij,ij->i", u, u))
    scale = np.minimum(1.0, radius / np.maximum(norm, 1e-300))
    return u * scale[:, None]


def shuttle(t: np.ndarray) -> np.ndarray:
    """Charger positions at steps t (int array, shape (N,)), shape (N, 2 chargers, 2)."""
    s = np.mod(CHARGER_SPEED * t[:, None], 2.0 * SHUTTLE_L)  # (N, 2) arc length on the loop
    along = np.where(s <= SHUTTLE_L, s, 2.0 * SHUTTLE_L - s)  # (N, 2) distance from A
    return SHUTTLE_A + SHUTTLE_DIR * along[:, :, None]


def membership(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """STL signals m_k = 0.5 - |x - c_k|, shape (N, 2); positive inside charger k."""
    diff = x[:, None, :] - c  # (N, 2, 2)
    return CHARGER_RADIUS - np.sqrt(np.einsum("nkj,nkj->nk", diff, diff))


def always_eventually(v: np.ndarray, g_lo: int, g_hi: int, f_lo: int, f_hi: int) -> np.ndarray:
    """Boolean G[g_lo,g_hi] F[f_lo,f_hi] v at t = 0, for each row of v (bool, (K, T)).

    Holds iff every t in [g_lo, g_hi] has some t' in [t+f_lo, t+f_hi] with v[t'].
    Vectorised with a cumulative count: with cs[:, j] = #true in v[:, :j], the number of true
    samples in [t+f_lo, t+f_hi] is cs[:, t+f_hi+1] - cs[:, t+f_lo]. Needs T >= g_hi+f_hi+1.
    """
    k, n = v.shape
    assert n >= g_hi + f_hi + 1, "trace too short to decide the task"
    cs = np.zeros((k, n + 1), dtype=np.int32)
    np.cumsum(v, axis=1, dtype=np.int32, out=cs[:, 1:])
    hits = cs[:, g_lo + f_hi + 1 : g_hi + f_hi + 2] - cs[:, g_lo + f_lo : g_hi + f_lo + 1]
    return np.all(hits > 0, axis=1)


def always_eventually_naive(v: np.ndarray, g_lo: int, g_hi: int, f_lo: int, f_hi: int) -> np.ndarray:
    """Reference loop for `always_eventually` (one row, one t, one t' at a time)."""
    out = np.empty(v.shape[0], dtype=bool)
    for i in range(v.shape[0]):
        ok = True
        for t in range(g_lo, g_hi + 1):
            if not any(bool(v[i, tp]) for tp in range(t + f_lo, t + f_hi + 1)):
                ok = False
                break
        out[i] = ok
    return out


def policy_random(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The `random` policy: ignores the observation, uniform in the disc of radius 0.2."""
    return sample_disc(rng, obs.shape[0], POLICY_RADIUS)


# ---------------------------------------------------------------------------------------------
# The batched environment
# ---------------------------------------------------------------------------------------------


class Case1Env:
    """N independent case-1 environments, no shield."""

    def __init__(self, n: int, rng: np.random.Generator):
        self.n = n
        self.rng = rng
        self.x = np.zeros((n, 2))  # agent positions x_t
        self.t = np.zeros(n, dtype=np.int64)  # step within the episode
        self.trace = np.zeros((n, HORIZON + 1, 2))  # m_k(0..t) of the current episode
        self.trace.fill(0.0)  # touch the pages now, so that faulting them in is not timed
        self.obs = np.zeros((n, OBS_DIM))
        self.rows = np.arange(n)
        # Statistics over finished episodes.
        self.episodes = 0
        self.satisfied = 0
        self.ret = np.zeros(n)  # return of the running episode
        self.return_sum = 0.0

    def reset(self) -> np.ndarray:
        """Reset all envs and return the first observation."""
        self._reset_rows(self.rows)
        self._write_obs()
        return self.obs

    def _reset_rows(self, rows: np.ndarray) -> None:
        """New episode for envs `rows`: new start, t = 0, trace restarted with m(0)."""
        k = rows.shape[0]
        self.x[rows] = START_CENTRE + sample_disc(self.rng, k, START_RADIUS)
        self.t[rows] = 0
        self.ret[rows] = 0.0
        c0 = np.broadcast_to(SHUTTLE_A, (k, 2, 2))  # shuttle(0): every charger at its A
        self.trace[rows, 0] = membership(self.x[rows], c0)

    def _write_obs(self) -> None:
        """obs = [x, y, (cx, cy, vx, vy) per charger, (H - t)/H], from the current state."""
        c = shuttle(self.t)
        vel = shuttle(self.t + 1) - c
        obs = self.obs
        obs[:, 0:2] = self.x
        obs[:, 2:4] = c[:, 0]
        obs[:, 4:6] = vel[:, 0]
        obs[:, 6:8] = c[:, 1]
        obs[:, 8:10] = vel[:, 1]
        obs[:, 10] = (HORIZON - self.t) / HORIZON

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every env by one step; returns (obs, reward, done), done => autoreset."""
        # 1. Dynamics: executed action (clipped to |u| <= U_MAX) plus disturbance |d| <= D_MAX.
        u = clip_disc(action, U_MAX)
        d = sample_disc(self.rng, self.n, D_MAX)
        self.x += u + d
        self.t += 1

        # 2. Reward on x_{t+1}: +1 in the goal disc, else -0.01 * distance to it.
        dist = np.linalg.norm(self.x - GOAL_CENTRE, axis=1)
        reward = np.where(dist <= GOAL_RADIUS, 1.0, -0.01 * (dist - GOAL_RADIUS))
        self.ret += reward

        # 3. Targets move (function of each env's own step) and the monitor records
        #    m_k(t+1) = 0.5 - |x_{t+1} - c_k(t+1)|.
        c = shuttle(self.t)
        self.trace[self.rows, self.t] = membership(self.x, c)

        # 4. Episode end: decide the STL task on the finished envs' traces, then reset them.
        done = self.t >= HORIZON
        if done.any():
            rows = np.flatnonzero(done)
            trace = self.trace if rows.shape[0] == self.n else self.trace[rows]
            v = np.max(trace, axis=2) >= 0.0  # charger1 | charger2, Boolean
            sat = always_eventually(v, G_LO, G_HI, F_LO, F_HI)
            self.episodes += rows.shape[0]
            self.satisfied += int(np.count_nonzero(sat))
            self.return_sum += float(self.ret[rows].sum())
            self._reset_rows(rows)

        # 5. Observation of the (possibly just reset) state.
        self._write_obs()
        return self.obs, reward, done


# ---------------------------------------------------------------------------------------------
# Benchmark
# ---------------------------------------------------------------------------------------------


def default_steps(n: int) -> int:
    """About 2e6 env-steps per N, at least one episode (300 steps), at most 20000 steps."""
    return int(min(20000, max(HORIZON, round(2e6 / n))))


def run(n: int, steps: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    env = Case1Env(n, rng)
    obs = env.reset()
    t0 = time.perf_counter()
    for _ in range(steps):
        action = policy_random(obs, rng)
        obs, _reward, _done = env.step(action)
    elapsed = time.perf_counter() - t0
    return {
        "envs": n,
        "steps": steps,
        "seconds": elapsed,
        "env_steps_per_s": n * steps / elapsed,
        "episodes": env.episodes,
        "satisfied": env.satisfied,
        "sat_rate": env.satisfied / env.episodes if env.episodes else None,
        "mean_return": env.return_sum / env.episodes if env.episodes else None,
    }


def self_check() -> bool:
    """Vectorised STL decision against the naive loop, and the shuttle against its definition."""
    rng = np.random.default_rng(12345)
    ok = True
    # Random Boolean traces with densities spread so that both verdicts occur often; plus
    # other window shapes (including F_LO > 0 and G_LO > 0) on shorter traces.
    cases = [(G_LO, G_HI, F_LO, F_HI, HORIZON + 1), (0, 5, 0, 2, 8), (3, 20, 2, 6, 30), (0, 0, 0, 0, 1)]
    for g_lo, g_hi, f_lo, f_hi, length in cases:
        k = 400
        p = rng.uniform(0.0, 0.12 if length > 100 else 0.8, size=(k, 1))
        v = rng.random((k, length)) < p
        v[0] = False
        v[1] = True
        fast = always_eventually(v, g_lo, g_hi, f_lo, f_hi)
        slow = always_eventually_naive(v, g_lo, g_hi, f_lo, f_hi)
        n_true = int(fast.sum())
        good = np.array_equal(fast, slow) and 0 < n_true < k
        ok &= good
        print(f"  G[{g_lo},{g_hi}] F[{f_lo},{f_hi}], T={length}: {k} traces, {n_true} true, "
              f"{'agree' if good else 'MISMATCH'}")
    # The shuttle: start at A, reach B at t = L/speed, back at A at 2L/speed, direction +-.
    t = np.arange(0, 2000)
    c = shuttle(t)
    ref = np.empty_like(c)
    for k in range(2):
        for i, ti in enumerate(t):
            s = (CHARGER_SPEED * ti) % (2 * SHUTTLE_L[k])
            along = s if s <= SHUTTLE_L[k] else 2 * SHUTTLE_L[k] - s
            ref[i, k] = SHUTTLE_A[k] + (SHUTTLE_B[k] - SHUTTLE_A[k]) / SHUTTLE_L[k] * along
    good = (np.allclose(c, ref, atol=1e-12) and np.allclose(c[0], SHUTTLE_A)
            and np.allclose(shuttle(np.array([round(8 / 0.03 * 3)]))[0], SHUTTLE_B, atol=0.03))
    speed = np.linalg.norm(np.diff(c, axis=0), axis=2)
    good &= bool(np.all(speed <= CHARGER_SPEED + 1e-12))
    ok &= good
    print(f"  shuttle: {'agree' if good else 'MISMATCH'}")
    # One short rollout: the trace holds m(t) of the executed positions, and obs is consistent.
    env = Case1Env(3, np.random.default_rng(7))
    obs = env.reset()
    xs = [obs[:, 0:2].copy()]
    for _ in range(HORIZON - 1):
        obs, _, done = env.step(policy_random(obs, env.rng))
        assert not done.any()
        xs.append(obs[:, 0:2].copy())
    xs = np.stack(xs, axis=1)  # (3, 300, 2)
    cs = shuttle(np.arange(HORIZON))  # (300, 2, 2)
    m = CHARGER_RADIUS - np.linalg.norm(xs[:, :, None, :] - cs[None], axis=3)
    good = np.allclose(env.trace[:, :HORIZON], m) and np.allclose(obs[:, 10], 1 / HORIZON)
    obs, _, done = env.step(policy_random(obs, env.rng))
    good &= bool(done.all()) and env.episodes == 3 and bool(np.all(obs[:, 10] == 1.0))
    ok &= good
    print(f"  rollout (trace, obs, autoreset): {'agree' if good else 'MISMATCH'}")
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 64, 4096, 65536])
    ap.add_argument("--steps", type=int, default=None,
                    help="steps per N (default: ~2e6 env-steps, in [300, 20000])")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="FILE", help="also write the results here")
    ap.add_argument("--check", action="store_true", help="run the self-tests and exit")
    args = ap.parse_args()

    if args.check:
        t0 = time.perf_counter()
        ok = self_check()
        print(f"self-check {'passed' if ok else 'FAILED'} in {time.perf_counter() - t0:.2f} s")
        return 0 if ok else 1

    results = []
    print(f"numpy {np.__version__}, Python {platform.python_version()}, seed {args.seed}, "
          f"policy random, no shield, task {TASK}")
    print()
    print("| N | steps | env-steps/s | episodes | satisfied | sat. rate | mean return |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for n in args.envs:
        steps = args.steps if args.steps is not None else default_steps(n)
        r = run(n, steps, args.seed)
        results.append(r)
        rate = "n/a" if r["sat_rate"] is None else f"{100 * r['sat_rate']:.2f} %"
        ret = "n/a" if r["mean_return"] is None else f"{r['mean_return']:.2f}"
        print(f"| {n} | {steps} | {r['env_steps_per_s']:,.0f} | {r['episodes']} | "
              f"{r['satisfied']} | {rate} | {ret} |", flush=True)
    if args.json:
        meta = {"numpy": np.__version__, "python": platform.python_version(),
                "seed": args.seed, "policy": "random", "task": TASK, "autoreset": "same-step"}
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "results": results}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
