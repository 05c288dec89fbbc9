//! `[flow]`: how the native melt flow is solved (when `physics.models`
//! names `flow`).

use serde::{Deserialize, Serialize};

/// `[flow]`: where the coupled flow is solved.
///
/// ```toml
/// [flow]
/// active_region = true        # solve only around the molten metal
/// active_margin_cells = 6     # cells between that metal and the region's walls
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
}

fn default_active_region() -> bool {
    true
}

fn default_margin() -> u32 {
    6
}

impl Default for FlowSpec {
    fn default() -> Self {
        FlowSpec { active_region: default_active_region(), active_margin_cells: default_margin() }
    }
}
