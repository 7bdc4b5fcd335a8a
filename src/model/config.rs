//! Vehicle parameters from a TOML file (`[vehicle]` table) and `NAME=VALUE` overrides.
//!
//! ```toml
//! [vehicle]
//! m_body = 400.0   # kg
//! e_s = 250.0      # N/m^3
//! g = 9.81         # m/s^2
//! contact = "unilateral"   # or "smooth" (the default)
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
        // Where: the line and column of the error's start, and the key's text there.
        message: match e.span() {
            Some(span) => {
                let before = &text[..span.start.min(text.len())];
                let line = before.matches('\n').count() + 1;
                let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
                let key = text
                    .lines()
                    .nth(line - 1)
                    .and_then(|l| l.split_once('='))
                    .map(|(k, _)| format!(" (key `{}`)", k.trim()))
                    .unwrap_or_default();
                format!("line {line}, column {column}{key}: {}", e.message())
            }
            None => e.message().to_string(),
        },
    })?;
    Ok(cfg.vehicle)
}

/// Reads a configuration file.
pub fn load_config(path: &Path) -> Result<VehicleParams> {
    // A file that cannot be read is bad input (exit 2), named, with the reason in words.
    let unreadable = |why: String| QcarError::Config {
        source_name: path.display().to_string(),
        message: why,
    };
    if path.is_dir() {
        return Err(unreadable("it is a directory, not a TOML file".into()));
    }
    let bytes = std::fs::read(path).map_err(|e| unreadable(crate::error::unreadable_reason(&e)))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        unreadable(format!(
            "not UTF-8 text (an invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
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
