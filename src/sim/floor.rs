//! The walker dynamics now live in [`crate::dynamics::floor`], shared with the predictive
//! controller; re-exported here under their old path.

pub use crate::dynamics::floor::*;
