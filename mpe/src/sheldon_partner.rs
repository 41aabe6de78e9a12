//! Sheldon: the scripted partner of reference §3.5 (`experiments/policy.py: SheldonPolicy`).
//!
//! A Sheldon has a fixed target landmark L. It reads the landmark's offset from its own observation,
//! (dx, dy) = (o[4 + 2L], o[5 + 2L]) = L − p, and outputs the 5-vector
//!
//! ```text
//! a = [0, max(dx, 0), max(−dx, 0), max(dy, 0), max(−dy, 0)]
//! u = 5 · (a₁ − a₂, a₃ − a₄) = 5 · (dx, dy)            (after the environment's decoding, §1.3)
//! ```
//!
//! a proportional controller whose force is neither normalised nor clipped (up to ≈ 14 at the start,
//! where learned agents can push at most 5 per axis). It ignores the other agents.

use crate::ACTION_DIM;

/// Index of the first relative landmark position in an observation (after velocity and position).
pub const LANDMARK_OFFSET: usize = 4;

/// The landmark whose offset in `obs` is shortest (the first of equals): the one a `nearest`
/// partner heads for.
pub fn nearest(obs: &[f32], landmarks: usize) -> usize {
    let mut best = (0, f32::INFINITY);
    for l in 0..landmarks {
        let dx = obs[LANDMARK_OFFSET + 2 * l];
        let dy = obs[LANDMARK_OFFSET + 2 * l + 1];
        let d = dx * dx + dy * dy;
        if d < best.1 {
            best = (l, d);
        }
    }
    best.0
}

/// A scripted agent that heads for one landmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sheldon {
    /// The landmark it heads for.
    pub target: usize,
}

impl Sheldon {
    /// A Sheldon heading for landmark `target` (0-based, below `n_landmarks`).
    pub fn new(target: usize) -> Self {
        Self { target }
    }

    /// The action for observation `obs`, written into `action` (5 values).
    pub fn act(&self, obs: &[f32], action: &mut [f32]) {
        assert_eq!(action.len(), ACTION_DIM, "one 5-vector");
        let dx = obs[LANDMARK_OFFSET + 2 * self.target];
        let dy = obs[LANDMARK_OFFSET + 2 * self.target + 1];
        action.copy_from_slice(&[
            0.0,
            dx.max(0.0),
            (-dx).max(0.0),
            dy.max(0.0),
            (-dy).max(0.0),
        ]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{EnvConfig, SimpleSpread};

    #[test]
    fn a_sheldon_splits_the_landmark_offset_into_the_positive_and_negative_action_slots() {
        let mut obs = [0.0f32; 18];
        obs[4..10].copy_from_slice(&[9.0, 9.0, 0.3, -0.7, 9.0, 9.0]);
        let mut a = [1.0f32; 5];
        Sheldon::new(1).act(&obs, &mut a);
        assert_eq!(a, [0.0, 0.3, 0.0, 0.0, 0.7]);
        obs[4..6].copy_from_slice(&[-1.5, 2.0]);
        Sheldon::new(0).act(&obs, &mut a);
        assert_eq!(a, [0.0, 0.0, 1.5, 2.0, 0.0]);
    }

    #[test]
    fn a_sheldon_pushes_with_five_times_the_offset_unclipped() {
        // Agents far apart (no contact force), at rest: after one step v = 0.1 · F, so F = 10 · v.
        let mut env = SimpleSpread::new(EnvConfig::default());
        env.set_state(
            &[[-0.9, -0.9], [0.9, 0.9], [0.9, -0.9]],
            &[[0.9, 0.9], [-0.5, 0.2], [0.0, 0.0]],
        );
        let mut obs = vec![0.0f32; 18];
        env.observe(0, &mut obs);
        let mut actions = [0.0f32; 15];
        Sheldon::new(0).act(&obs, &mut actions[..5]);
        env.step(&actions);
        let v = env.agents()[0].vel;
        let expected_force = [5.0 * 1.8, 5.0 * 1.8];
        for d in 0..2 {
            assert!((10.0 * v[d] - expected_force[d]).abs() < 1e-5, "{v:?}");
        }
        assert!(
            expected_force[0] > 5.0,
            "the force exceeds what a softmax action can produce"
        );
    }
}
