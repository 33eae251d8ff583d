//! Unit tests of the config loaders (task overrides, path resolution, serialization).
