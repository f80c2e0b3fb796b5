//! The paper's silo.

use crate::config::Config;
use crate::error::ConfigError;

/// Geometric feasibility of a silo configuration.
pub struct SiloGeometryCheck;

impl SiloGeometryCheck {
    pub fn check(_config: &Config) -> Result<(), ConfigError> {
        Ok(())
    }
}
