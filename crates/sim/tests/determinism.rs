//! Determinism is a contract: the same seed gives the same bits for any thread count and any
//! batch split.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use shield::Mode;
use sim::batch::{Batch, Outputs, Scaled};
use sim::rollout::{RolloutConfig, run};
use sim::{Policy, Scenario};

/// Every observation and reward of `steps` batched steps, as bits.
fn batch_bits(scenario: &str, n: usize, threads: usize, steps: usize) -> Vec<u64> {
    let sc = Arc::new(Scenario::preset(scenario).unwrap());
    let mut b = Batch::new(sc, n, Mode::Exact, 7, threads).unwrap();
    let mut out = Outputs::for_batch(&b);
    b.reset(Some(7), &mut out.obs).unwrap();
    let mut bits: Vec<u64> = out.obs.iter().map(|v| v.to_bits()).collect();
    for k in 0..steps {
        // A fixed pseudo-random action per env and step (independent of threads).
        let actions: Vec<f64> =
            (0..2 * n).map(|i| (((i * 31 + k * 17) % 41) as f64 / 20.0 - 1.0) * 0.2).collect();
        b.step(&actions, out.buffers(true)).unwrap();
        let o = &out;
        bits.extend(o.obs.iter().chain(&o.rewards).map(|v| v.to_bits()));
        bits.extend(
            o.executed
                .iter()
                .chain(&o.u_cbf)
                .chain(&o.barrier)
                .chain(&o.slack)
                .map(|v| v.to_bits()),
        );
        bits.extend(o.truncated.iter().chain(&o.intervened).map(|&t| u64::from(t)));
        for (i, s) in b.take_finished() {
            bits.extend([
                i as u64,
                s.robustness.to_bits(),
                s.ret.to_bits(),
                u64::from(s.satisfied),
            ]);
        }
    }
    bits
}

#[test]
fn batched_steps_are_bit_identical_for_1_2_and_4_threads() {
    for scenario in ["case1", "case2"] {
        // 130 envs (not a multiple of the work chunk) over 320 steps: every env finishes an
        // episode and starts the next.
        let one = batch_bits(scenario, 130, 1, 320);
        assert_eq!(one, batch_bits(scenario, 130, 2, 320), "{scenario}: 2 threads differ");
        assert_eq!(one, batch_bits(scenario, 130, 4, 320), "{scenario}: 4 threads differ");
    }
}

#[test]
fn a_batch_split_does_not_change_an_environment() {
    // Environment i of a batch of 130 and of a batch of 10 sees the same stream: the first 10
    // environments' observations and rewards agree at every step.
    let first_ten = |n: usize, threads: usize| {
        let sc = Arc::new(Scenario::preset("case2").unwrap());
        let mut b = Batch::new(sc, n, Mode::Exact, 7, threads).unwrap();
        let dim = b.obs_dim();
        let mut out = Outputs::for_batch(&b);
        b.reset(Some(7), &mut out.obs).unwrap();
        let mut bits: Vec<u64> = out.obs[..10 * dim].iter().map(|v| v.to_bits()).collect();
        for k in 0..50 {
            let actions: Vec<f64> =
                (0..2 * n).map(|i| (((i * 31 + k * 17) % 41) as f64 / 20.0 - 1.0) * 0.2).collect();
            b.step(&actions, out.buffers(true)).unwrap();
            let (obs, rewards) = (&out.obs[..10 * dim], &out.rewards[..10]);
            bits.extend(obs.iter().chain(rewards).map(|v| v.to_bits()));
        }
        bits
    };
    assert_eq!(first_ten(130, 2), first_ten(10, 1));
    let sc = Arc::new(Scenario::preset("case2").unwrap());
    let mut a = Batch::new(Arc::clone(&sc), 130, Mode::Exact, 3, 2).unwrap();
    let mut b = Batch::new(sc, 5, Mode::Exact, 3, 2).unwrap();
    let dim = a.obs_dim();
    let (mut oa, mut ob) = (vec![0.0; 130 * dim], vec![0.0; 5 * dim]);
    a.reset(Some(3), &mut oa).unwrap();
    b.reset(Some(3), &mut ob).unwrap();
    assert_eq!(
        oa[..5 * dim].iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        ob.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn rollouts_are_bit_identical_for_1_2_and_4_threads() {
    let sc = Arc::new(Scenario::preset("case2").unwrap());
    let stats = |threads| {
        let cfg = RolloutConfig {
            first_episode: 0,
            episodes: 100,
            policy: Policy::Random.into(),
            policy_noise: 0.0,
            mode: Mode::CbfQp,
            threads,
            seed: 11,
            record_episodes: 0,
        };
        let r = run(Arc::clone(&sc), &cfg, &|_| {}, &mut |_, _| Ok(()), &AtomicBool::new(false))
            .unwrap();
        r.episodes
            .iter()
            .flat_map(|e| {
                [
                    e.robustness.to_bits(),
                    e.ret.to_bits(),
                    e.min_barrier.to_bits(),
                    e.total_slack.to_bits(),
                    e.interventions,
                ]
            })
            .collect::<Vec<u64>>()
    };
    let one = stats(1);
    assert_eq!(one, stats(2));
    assert_eq!(one, stats(4));
}

#[test]
fn step_info_reports_the_shield_and_same_step_reset_starts_the_next_episode() {
    let sc = Arc::new(Scenario::preset("case1").unwrap());
    let horizon = sc.horizon as usize;
    let u_max = sc.u_max;
    let n = 3;
    let mut b = Batch::new(sc, n, Mode::Exact, 5, 1).unwrap();
    let dim = b.obs_dim();
    let mut out = Outputs::for_batch(&b);
    b.reset(Some(5), &mut out.obs).unwrap();
    // Full speed along +x: the exact shield must bend it at some point of every episode.
    let actions: Vec<f64> = (0..n).flat_map(|_| [u_max, 0.0]).collect();
    let mut intervened = 0;
    for step in 1..=horizon {
        b.step(&actions, out.buffers(true)).unwrap();
        let Outputs { executed: exe, u_cbf: cbf, barrier: bar, intervened: inter, .. } = &out;
        for k in 0..n {
            // executed = u_rl + u_cbf, and the exact shield keeps the barrier non-negative.
            let sum = [actions[2 * k] + cbf[2 * k], actions[2 * k + 1] + cbf[2 * k + 1]];
            assert!((sum[0] - exe[2 * k]).abs() < 1e-12 && (sum[1] - exe[2 * k + 1]).abs() < 1e-12);
            assert!(bar[k] >= 0.0, "barrier {} at step {step}", bar[k]);
            assert_eq!(inter[k], cbf[2 * k].hypot(cbf[2 * k + 1]) > 1e-12 * u_max);
            intervened += usize::from(inter[k]);
        }
        assert_eq!(out.truncated.iter().all(|&t| t), step == horizon);
    }
    assert!(intervened > 0);
    assert_eq!(b.take_finished().len(), n);
    assert_eq!(b.episode(0), Some(0));
    // Same-step reset: every env starts episode 1 and reports its first observation.
    assert_eq!(b.reset_finished(&mut out.obs).unwrap(), n);
    assert_eq!(b.episode(0), Some(1));
    assert_eq!(out.obs[dim - 1], 1.0, "time left of a fresh episode");
    assert_eq!(b.reset_finished(&mut out.obs).unwrap(), 0);
    // A wrong buffer is an error, not a panic.
    assert!(b.reset_finished(&mut out.obs[1..]).is_err());
}

/// Environment `i`'s outputs over `steps` steps of a batch of `n` (threads 2), as bits:
/// observation, reward, executed action, `u_cbf`, barrier, slack, flags.
fn env_bits(n: usize, i: usize, steps: usize) -> Vec<u64> {
    let sc = Arc::new(Scenario::preset("case1").unwrap());
    let mut b = Batch::new(sc, n, Mode::Exact, 11, 2).unwrap();
    let dim = b.obs_dim();
    let mut out = Outputs::for_batch(&b);
    b.reset(Some(11), &mut out.obs).unwrap();
    let mut bits = Vec::new();
    for k in 0..steps {
        // Each env's action depends on its index and the step only, not on the batch size.
        let actions: Vec<f64> = (0..n)
            .flat_map(|e| {
                let a = (e * 7 + k) as f64 * 0.37;
                [0.2 * a.cos(), 0.2 * a.sin()]
            })
            .collect();
        b.step(&actions, out.buffers(true)).unwrap();
        let o = &out;
        bits.extend(o.obs[i * dim..(i + 1) * dim].iter().map(|v| v.to_bits()));
        bits.extend(
            [&o.executed[2 * i..2 * i + 2], &o.u_cbf[2 * i..2 * i + 2]]
                .concat()
                .iter()
                .chain([o.rewards[i], o.barrier[i], o.slack[i]].iter())
                .map(|v| v.to_bits()),
        );
        bits.extend([o.truncated[i], o.intervened[i]].map(u64::from));
    }
    bits
}

#[test]
fn every_piece_of_a_parallel_step_writes_its_own_environments() {
    // Environment i of a batch of i + 1 (on the calling thread up to 64 environments, else in
    // pieces of 64 on the pool) and of a batch of 130 (three pieces on the pool): its outputs,
    // info included, are the same wherever its piece lies.
    for i in [0, 5, 63, 64, 70, 129] {
        let alone = env_bits(i + 1, i, 40);
        let big = env_bits(130, i, 40);
        assert_eq!(alone, big, "environment {i}");
    }
}

/// The library itself refuses counts out of range, whoever calls it (the CLI and Python check
/// them first, with their own messages).
#[test]
fn counts_out_of_range_are_refused_by_the_library() {
    let sc = Arc::new(Scenario::preset("case1").unwrap());
    let batch_err = |n, threads| {
        Batch::new(Arc::clone(&sc), n, Mode::Exact, 0, threads).unwrap_err().to_string()
    };
    assert_eq!(batch_err(0, 1), "environments = 0 must be in [1, 1048576]");
    assert_eq!(batch_err(sim::MAX_ENVS + 1, 1), "environments = 1048577 must be in [1, 1048576]");
    assert_eq!(batch_err(2, 0), "threads = 0 must be in [1, 256]");
    assert_eq!(batch_err(2, sim::MAX_THREADS + 1), "threads = 257 must be in [1, 256]");
    let rollout_err = |episodes, threads| {
        let cfg = RolloutConfig {
            first_episode: 0,
            episodes,
            policy: Policy::Zero.into(),
            policy_noise: 0.0,
            mode: Mode::Exact,
            threads,
            seed: 0,
            record_episodes: 0,
        };
        run(Arc::clone(&sc), &cfg, &|_| {}, &mut |_, _| Ok(()), &AtomicBool::new(false))
            .unwrap_err()
            .to_string()
    };
    assert_eq!(rollout_err(0, 1), "episodes = 0 must be in [1, 100000000]");
    assert_eq!(
        rollout_err(u64::MAX, 1),
        "episodes = 18446744073709551615 must be in [1, 100000000]"
    );
    assert_eq!(rollout_err(1, 1000), "threads = 1000 must be in [1, 256]");
}

/// Actions read in place from a learner's float32 array (`step_with` on [`Scaled`]) step the
/// batch exactly as the f64 copy scaled first does; the executed actions in learner units are
/// `clip(u / scale, -1, 1)` as float32 for any scale; and the statistics of ended episodes wait
/// for `take_finished`, however many steps later it comes, while steps that end none give none.
#[test]
fn scaled_actions_step_as_their_f64_copy_and_ended_episodes_wait_to_be_taken() {
    let sc = Arc::new(Scenario::preset("case2").unwrap());
    let (u_max, horizon) = (sc.u_max, sc.horizon as usize);
    let n = 70; // more than one chunk of work
    let mut a = Batch::new(Arc::clone(&sc), n, Mode::Exact, 3, 2).unwrap();
    let mut b = Batch::new(sc, n, Mode::Exact, 3, 2).unwrap();
    let mut out_a = Outputs::for_batch(&a);
    let mut out_b = Outputs { action_scale: u_max, ..Outputs::for_batch(&b) };
    a.reset(Some(3), &mut out_a.obs).unwrap();
    b.reset(Some(3), &mut out_b.obs).unwrap();
    let learner = |u: f64, s: f64| (u / s).clamp(-1.0, 1.0) as f32;
    for step in 1..=horizon + 1 {
        let units: Vec<f32> =
            (0..2 * n).map(|j| (((j * 13 + step * 7) % 29) as f32 / 14.0 - 1.0) * 1.3).collect();
        let scaled: Vec<f64> = units.iter().map(|&v| f64::from(v) * u_max).collect();
        a.step(&scaled, out_a.buffers(true)).unwrap();
        b.step_with(&Scaled { values: &units[..], scale: u_max }, out_b.buffers(true)).unwrap();
        assert!(out_a.obs.iter().zip(&out_b.obs).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(out_a.executed, out_b.executed);
        for (j, &u) in out_a.executed.iter().enumerate() {
            assert_eq!(out_a.executed_action[j], learner(u, 1.0), "value {j}, step {step}");
            assert_eq!(out_b.executed_action[j], learner(u, u_max), "value {j}, step {step}");
        }
        assert_eq!(a.take_finished().len(), if step == horizon { n } else { 0 }, "step {step}");
        // `b` is not asked at the last step, only after the step that starts new episodes.
        if step < horizon {
            assert!(b.take_finished().is_empty(), "step {step}");
        }
    }
    let late = b.take_finished();
    assert_eq!(late.len(), n);
    assert!(late.iter().enumerate().all(|(k, (i, s))| *i == k && s.steps == horizon as u64));
    assert!(b.take_finished().is_empty());
}

/// Every environment of a batch of several chunks executes its own action, read at its own
/// index, through both [`Batch::step`] and [`Batch::step_with`] (no shield, actions inside the
/// input bound, so each executed action is the one given).
#[test]
fn each_environment_reads_its_own_action_in_every_chunk() {
    let sc = Arc::new(Scenario::preset("case1").unwrap());
    let u_max = sc.u_max;
    let n = 130; // two full chunks and a short one
    let mut b = Batch::new(sc, n, Mode::None, 1, 2).unwrap();
    let mut out = Outputs::for_batch(&b);
    b.reset(Some(1), &mut out.obs).unwrap();
    for step in 0..3 {
        let units: Vec<f32> =
            (0..2 * n).map(|j| ((j * 7 + step) % 97) as f32 / 97.0 * 0.7 - 0.35).collect();
        let scaled: Vec<f64> = units.iter().map(|&v| f64::from(v) * u_max).collect();
        if step % 2 == 0 {
            b.step(&scaled, out.buffers(true)).unwrap();
        } else {
            b.step_with(&Scaled { values: &units[..], scale: u_max }, out.buffers(true)).unwrap();
        }
        assert_eq!(out.executed, scaled, "step {step}");
    }
}

/// Actions that panic when environment `at` asks for its action.
struct PanicAt {
    values: Vec<f64>,
    at: usize,
}

impl sim::batch::Actions for PanicAt {
    fn values(&self) -> usize {
        self.values.len()
    }

    fn action(&self, k: usize) -> shield::Vec2 {
        assert_ne!(k, self.at, "a panic inside the step");
        shield::Vec2::new(self.values[2 * k], self.values[2 * k + 1])
    }
}

/// A step that panics part-way (one thread, so the chunks before the panicking one ran)
/// still hands over the statistics of the episodes it ended.
#[test]
fn episodes_ended_by_a_step_that_panicked_are_still_taken() {
    let sc = Arc::new(Scenario::preset("case1").unwrap());
    let horizon = sc.horizon as usize;
    let n = 130;
    let mut b = Batch::new(sc, n, Mode::None, 2, 1).unwrap();
    let mut out = Outputs::for_batch(&b);
    b.reset(Some(2), &mut out.obs).unwrap();
    let zeros = vec![0.0; 2 * n];
    for _ in 1..horizon {
        b.step(&zeros, out.buffers(false)).unwrap();
    }
    assert!(b.take_finished().is_empty());
    let last = PanicAt { values: zeros.clone(), at: 100 };
    let panicked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        b.step_with(&last, out.buffers(false))
    }));
    assert!(panicked.is_err());
    let ended = b.take_finished();
    assert!(ended.len() >= 64, "the first chunk's {} episodes", ended.len());
}
