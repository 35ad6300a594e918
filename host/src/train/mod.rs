//! PPO training of the policy on the twin (paper section 2.5, Table 2),
//! written out by hand: a batched MLP with its backward pass
//! ([`net`], gradient-checked against finite differences), the seven-headed
//! action distribution ([`heads`]), GAE ([`gae`]), the clipped surrogate
//! ([`ppo`]), Adam ([`adam`]), and the loop ([`trainer`]) over the
//! vectorised environments of [`crate::env`].

pub mod adam;
pub mod card;
pub mod card_refresh;
pub mod config;
pub mod eval;
pub mod gae;
pub mod heads;
pub mod net;
pub mod obs_norm;
pub mod plot;
pub mod ppo;
pub mod run;
pub mod trainer;

pub use config::{PpoConfig, PpoConfigError};
pub use trainer::{TrainState, Trainer, UpdateStats};
