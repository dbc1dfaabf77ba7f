//! Augmented random search (Mania, Guy & Recht, "Simple random search provides a competitive
//! approach to reinforcement learning", NeurIPS 2018): a linear policy on normalised observed
//! states trained from rollouts, and the policy it gives as an equilibrium policy.

mod normaliser;
mod policy;
mod trainer;

pub use normaliser::StateNormaliser;
pub use policy::{ArsLinearPolicy, ArsPolicyError, PolicyFile, POLICY_FORMAT};
pub use trainer::{
    train, ArsSettings, ArsSettingsError, Iteration, Rollout, TrainError, TrainProblem, Trained,
};
