//! Trajectory evaluation (being written).
