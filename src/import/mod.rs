//! Importers from other recorders' formats into the crate's recorded-dataset format.

pub mod optiodom;
