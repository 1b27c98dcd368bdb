//! Localizers (being written).
