//! Configuration files: robot, task and gains TOML schemas, loading and validation with spans.
