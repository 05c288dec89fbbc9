//! slmsim: powder-scale simulation of selective laser melting.
//!
//! Data flows one way: scene -> deposit -> alpha -> melt -> surface -> next
//! layer (docs/design.md). `native` is the embedded solver; `engines` drives
//! the reference engines as processes.

pub mod engines;
pub mod formats;
pub mod geometry;
pub mod material;
pub mod mesh;
pub mod native;
pub mod pipeline;
pub mod report;
pub mod scene;
pub mod studies;
