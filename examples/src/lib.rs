//! Host side of pendulum-mpc: a RealAIGym-faithful double-pendulum simulator, the AI Olympics
//! competition protocol, the robustness benchmark, the `serve` line protocol, and plots.
#![deny(missing_docs)]

pub mod bench;
pub mod bound;
pub mod competition;
pub mod controller;
pub mod model;
pub mod mpc_glue;
pub mod output;
pub mod own_model;
pub mod plots;
pub mod report;
pub mod robustness;
pub mod serve;
pub mod sim;
