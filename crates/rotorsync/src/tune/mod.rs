//! Tuning: optimizers and the simulation as an objective.

pub mod optim;
