//! The native solver: no I/O, no async. Everything here is a pure function of
//! its inputs, threaded with rayon.

pub mod cg;
pub mod clock;
pub mod consolidate;
pub mod dem;
pub mod flow;
pub mod interface;
pub mod laser;
pub mod melt;
pub mod optics;
pub mod reduce;
pub mod stability;
pub mod state;
pub mod thermal;
pub mod vof;
