//! Scenario description: serde types, validation and the built-in presets.
