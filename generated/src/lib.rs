//! The double-pendulum code emitted by `mpc-codegen` at build time.
#![no_std]
#![deny(missing_docs)]
