//! Ready scenarios built on the physics core.

pub mod silo;
