//! Vehicle parameters from a TOML file (`[vehicle]` table) and `NAME=VALUE` overrides.
//!
//! ```toml
//! [vehicle]
//! m_body = 400.0   # kg
//! e_s = 250.0      # N/m^3
//! ```
//! Missing keys keep the case-study defaults; unknown keys are an error.

use std::path::Path;

use serde::Deserialize;

use crate::error::{QcarError, Result};
use crate::model::{VEHICLE_PARAM_NAMES, VehicleParams};

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    #[serde(default)]
    vehicle: VehicleParams,
}

/// Parses a configuration text (`source_name` names it in errors).
pub fn parse_config(text: &str, source_name: &str) -> Result<VehicleParams> {
    let cfg: ConfigFile = toml::from_str(text).map_err(|e| QcarError::Config {
        source_name: source_name.to_string(),
        message: e.message().to_string(),
    })?;
    Ok(cfg.vehicle)
}

/// Reads a configuration file.
pub fn load_config(path: &Path) -> Result<VehicleParams> {
    let text = std::fs::read_to_string(path).map_err(|source| QcarError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_config(&text, &path.display().to_string())
}

/// Applies one `NAME=VALUE` override (errors name the assignment as their source).
pub fn apply_override(params: &mut VehicleParams, assignment: &str) -> Result<()> {
    let err = |message: String| QcarError::Config {
        source_name: assignment.to_string(),
        message,
    };
    let (name, value) = assignment
        .split_once('=')
        .ok_or_else(|| err("expected NAME=VALUE".into()))?;
    let (name, value) = (name.trim(), value.trim());
    let slot = params.field_mut(name).ok_or_else(|| {
        err(format!(
            "unknown parameter `{name}`; known: {}",
            VEHICLE_PARAM_NAMES.join(", ")
        ))
    })?;
    *slot = value
        .parse::<f64>()
        .map_err(|_| err(format!("`{value}` is not a number")))?;
    Ok(())
}

/// The vehicle from an optional file and overrides, validated.
pub fn resolve_vehicle(config: Option<&Path>, overrides: &[String]) -> Result<VehicleParams> {
    let mut params = match config {
        Some(path) => load_config(path)?,
        None => VehicleParams::default(),
    };
    for o in overrides {
        apply_override(&mut params, o)?;
    }
    params.validate()?;
    Ok(params)
}
