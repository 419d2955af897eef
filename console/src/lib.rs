//! The operator console (`sabir-console`): the paper's GUI in a terminal. One full screen shows
//! the delegator's state, the task and its motion, the needle (tip, depth, force), the monitor
//! (alive, degraded or silent; its smoothed score against the threshold over the last seconds;
//! prediction; processing time; samples lost) and the alarms with the motor or subsystem each
//! points at and its top variables; keys stop the needle, enter an insert or move task (the
//! delegator's answer shown at once), return home, and decide after a halt.
//!
//! It is a client like `controller status` and `monitor watch`: iceoryx2 subscriptions with safe
//! overflow and the delegator's operator socket, so it never slows the 2 kHz processes. With
//! `--zenoh ENDPOINT --rig R` it watches a rig on another host through that rig's bridge
//! instead ([`remote`]): the same screen, and of the commands only those the network takes
//! (stop, resume, retract, abort). The pure
//! parts (state, form, keys, view) are tested without a terminal; `live`, `remote`, `feed` and
//! `app` hold the process and terminal ends.

pub mod action;
pub mod app;
pub mod cli;
pub mod error;
pub mod explain;
pub mod feed;
pub mod fixtures;
pub mod form;
pub mod keys;
pub mod live;
pub mod remote;
pub mod state;
pub mod view;
