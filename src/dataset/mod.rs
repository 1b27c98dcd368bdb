//! Recorded datasets (being written).
