//! placeholder
pub mod joint_loop;
pub mod pole_placement;
