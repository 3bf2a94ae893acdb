//! Shared helpers for the workspace integration tests (none needed yet).
