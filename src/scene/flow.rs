//! `[flow]`: how the native melt flow is solved (when `physics.models`
//! names `flow`).

use serde::{Deserialize, Serialize};

/// `[flow]`: where the coupled flow is solved.
///
/// ```toml
/// [flow]
/// active_region = true        # solve only around the molten metal
/// active_margin_cells = 6     # cells between that metal and the region's walls
/// debris_cells = 1.0          # remove metal fragments smaller than this (cell volumes)
/// max_speed = 300.0           # m/s: a faster face stops the run (the last good state kept)
/// pressure_tolerance = 1e-10  # relative residual of each pressure solve
/// stage_limits = 1            # explicit step limits one stage step spans (dt = "auto")
/// ```
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FlowSpec {
    /// Solve the flow (momentum, interface, enthalpy advection) only in a
    /// box around the molten metal, plus a margin, up to the open top;
    /// `false` solves the whole domain.
    /// `active_region = true`
    #[serde(default = "default_active_region")]
    pub active_region: bool,
    /// Cells between the molten metal and the region's walls.
    /// `active_margin_cells = 6`
    #[serde(default = "default_margin")]
    pub active_margin_cells: u32,
    /// Metal fragments (connected, wholly inside the flow's region) that
    /// hold less than this many cell volumes are unresolved debris: they are
    /// removed and booked as spatter (`native::flow::debris`); 0 keeps them.
    /// `debris_cells = 1.0`
    #[serde(default = "default_debris")]
    pub debris_cells: f64,
    /// The sane bound on the face speed, m/s: a stage step whose flow is
    /// faster anywhere stops the run with the state before it kept as the
    /// checkpoint. A stop control, not physics: `--resume` may change it.
    /// `max_speed = 300.0`
    #[serde(default = "default_max_speed")]
    pub max_speed: f64,
    /// Relative residual `|b - A p| / |b|` at which each pressure solve
    /// stops: the divergence left in the corrected velocity, relative to
    /// the predictor's. Looser saves pressure iterations; on the paper's
    /// powder bed it did not save time (docs/performance.md, "What did not
    /// help").
    /// `pressure_tolerance = 1e-10`
    #[serde(default = "default_pressure_tolerance")]
    pub pressure_tolerance: f64,
    /// With `dt = "auto"`: how many explicit step limits one stage step
    /// spans. Every coupled sub-step stays within one limit and the
    /// interface Courant number; a longer stage step wastes less of the
    /// last sub-step of each (on the paper's powder bed 4 took 18 % fewer
    /// sub-steps, the pool's means within the noise of reruns:
    /// docs/performance.md, "Stage steps of four limits"). The region
    /// update, debris removal, bound checks and the last good state happen
    /// once per stage step. A fixed `time.dt` is always the stage step.
    /// `stage_limits = 1`
    #[serde(default = "default_stage_limits")]
    pub stage_limits: u32,
}

/// One limit per stage step, as before the key existed.
fn default_stage_limits() -> u32 {
    1
}

/// 1e-10, the native solver's own default.
fn default_pressure_tolerance() -> f64 {
    1.0e-10
}

/// 300 m/s, about the sound speed in the gas (melt pools run at 0.1-10
/// m/s): the native solver's own default bound.
fn default_max_speed() -> f64 {
    300.0
}

fn default_debris() -> f64 {
    1.0
}

fn default_active_region() -> bool {
    true
}

fn default_margin() -> u32 {
    6
}

impl Default for FlowSpec {
    fn default() -> Self {
        FlowSpec {
            active_region: default_active_region(),
            active_margin_cells: default_margin(),
            debris_cells: default_debris(),
            max_speed: default_max_speed(),
            pressure_tolerance: default_pressure_tolerance(),
            stage_limits: default_stage_limits(),
        }
    }
}
