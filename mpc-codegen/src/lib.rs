//! Build-time generator of specialized Rust for NMPC models.
#![deny(missing_docs)]
