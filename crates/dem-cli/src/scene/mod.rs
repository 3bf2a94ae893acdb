//! Scenes: the TOML that describes a run, checked and resolved into a [`Plan`].
//!
//! - [`schema`]: the tables as written; every table denies unknown keys and every
//!   value keeps its place in the file.
//! - [`plan`]: the resolved run, in the library's (`dem-sim`'s) types.
//! - resolution ([`load`]): an error says file:line:column, the key's path, and
//!   what is allowed. The layout and every key are in docs/scenes.md.

pub mod plan;
mod resolve;
pub mod schema;

pub use plan::*;
pub use resolve::{DEFAULT_FRAMES, DEFAULT_SAFETY, DEFAULT_SERIES, load, load_text};
