//! The walker's planar dynamics, its brakes and the floor contact (thesis ch. 5.1, 3.3), in a room
//! of their own so that the simulator (`sim`, the true plant) and the predictive controller
//! (`control::predictive`, its model of the plant) step the very same equations: nothing is
//! derived twice. Knows about `config`, `geometry` and `sensors` only.

pub mod brakes;
pub mod floor;
pub mod walker;

pub use brakes::BrakeSim;
pub use floor::{FloorCondition, FloorError, Traction};
pub use walker::{
    AppliedHandleForces, DynamicsError, DynamicsParams, SteadyState, WalkerSim, WalkerState,
    WalkerStepReport, WheelReport, WheelState, DEFAULT_MAX_STEP_S,
};
