//! Acting with the actor networks, one observation per agent (batch 1).
//!
//! `sample`: a_i = softmax(π_i(o_i) + g), g ~ Gumbel (training, reference §2.3);
//! `mode`:   a_i = softmax(π_i(o_i))       (deterministic evaluation, the intentions fork's flag).

use mpe::ACTION_DIM;
use nalgebra::DMatrix;
use nn::gumbel::{gumbel_noise, softmax_in_place};
use nn::{Activations, Mlp};
use rand::Rng;

/// How actions are drawn from the logits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionMode {
    /// Gumbel-softmax sample (exploration).
    Sample,
    /// softmax(logits), no noise.
    Mode,
}

/// The actor networks of all trainers (indexed by trainer id, see `common::seating`) and their
/// batch-1 buffers.
#[derive(Debug, Clone)]
pub struct Policy {
    actors: Vec<Mlp>,
    input: DMatrix<f32>,
    act: Vec<Activations<f32>>,
}

impl Policy {
    /// The policy of `actors` (at least one, all of one shape), with its batch-1 buffers.
    pub fn new(actors: Vec<Mlp>) -> Self {
        assert!(!actors.is_empty());
        let shape = actors[0].shape();
        assert!(
            actors.iter().all(|a| a.shape() == shape),
            "all actors share one shape"
        );
        assert_eq!(shape.output, ACTION_DIM);
        let act = actors
            .iter()
            .map(|a| Activations::new(a.shape(), 1))
            .collect();
        Self {
            input: DMatrix::zeros(shape.input, 1),
            act,
            actors,
        }
    }

    /// Actor networks held: one per trainer id (n for vanilla and shuffle, 1 shared, n·K ensemble).
    pub fn n_agents(&self) -> usize {
        self.actors.len()
    }

    /// The actor networks, indexed by trainer id.
    pub fn actors(&self) -> &[Mlp] {
        &self.actors
    }

    /// Replaces the weights of actor `i` with `params` (same layout, same length).
    pub fn set_params(&mut self, i: usize, params: &[f32]) {
        self.actors[i].params_mut().copy_from_slice(params);
    }

    /// Agent `i`'s action for observation `obs`, written into `action` (5 values). Keeps the
    /// activations of this forward pass (see [`Self::activations`]).
    pub fn act(
        &mut self,
        i: usize,
        obs: &[f32],
        mode: ActionMode,
        rng: &mut impl Rng,
        action: &mut [f32],
    ) {
        self.act_with_h1(i, obs, mode, rng, action, |_| {});
    }

    /// [`Self::act`] with `edit` applied to the first hidden layer h1 (H values, post-ReLU) before the
    /// rest of the forward pass: the same forward pass, cut after h1 (`Mlp::forward_to_h1`,
    /// `Mlp::forward_from_h1`). The kept activations hold the edited h1.
    pub fn act_with_h1(
        &mut self,
        i: usize,
        obs: &[f32],
        mode: ActionMode,
        rng: &mut impl Rng,
        action: &mut [f32],
        edit: impl FnOnce(&mut [f32]),
    ) {
        self.input.as_mut_slice().copy_from_slice(obs);
        self.actors[i].forward_to_h1(&self.input, &mut self.act[i]);
        edit(self.act[i].h1.as_mut_slice());
        self.actors[i].forward_from_h1(&mut self.act[i]);
        action.copy_from_slice(self.act[i].out.as_slice());
        if mode == ActionMode::Sample {
            for a in action.iter_mut() {
                *a += gumbel_noise::<f32>(rng);
            }
        }
        softmax_in_place(action);
    }

    /// The activations (h1, h2 post-ReLU, logits) of agent `i`'s last forward pass.
    pub fn activations(&self, i: usize) -> &Activations<f32> {
        &self.act[i]
    }
}
