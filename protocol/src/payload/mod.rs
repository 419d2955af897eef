//! Every payload that crosses a process boundary, one file per concern.

pub mod alarm;
pub mod command;
pub mod control;
pub mod fault;
pub mod hardware;
pub mod plan;
pub mod software;
pub mod status;
pub mod truth;
