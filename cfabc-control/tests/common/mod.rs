#![allow(dead_code)]
// Index loops over stations and channels read like the equations.
#![allow(clippy::needless_range_loop)]
pub mod rigid;
