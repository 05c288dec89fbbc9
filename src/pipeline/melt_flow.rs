//! The melt stage's solver built from the scene: conduction only, or the
//! coupled flow when the scene names `flow` ([`crate::native::melt`]).

use crate::material::flow::FlowLaw;
use crate::mesh::{BoxFace, Side};
use crate::native::flow::active::ActiveRegion;
use crate::native::flow::melt::MeltFlowError;
use crate::native::flow::step::FlowTerms;
use crate::native::melt::{Stepper, StepperError};
use crate::native::thermal::ThermalSolver;
use crate::native::vof::{NormalMethod, Scheme, Settings};
use crate::scene::schema::{PhysicsModel, VofNormals, VofScheme};
use crate::scene::Scene;

/// Build the flow solver around `thermal` when the scene names `flow`.
pub fn stepper(scene: &Scene, thermal: ThermalSolver, dt: f64) -> Result<Stepper, StepperError> {
    let s = &scene.spec;
    if !s.physics.has(PhysicsModel::Flow) {
        return Ok(Stepper::conduction(thermal));
    }
    let h = thermal.grid().cell_size;
    let mut law = FlowLaw::new(&scene.material);
    // The explicit viscous step is stable at dt up to this metal viscosity;
    // above it the Darcy term, not viscosity, holds the solid (law.rs).
    law.viscosity_cap = 0.5 * law.metal_density * h * h / (6.0 * dt);
    let terms = FlowTerms::from_physics(&s.physics);
    let mut sides = [Side::Wall; 6];
    sides[BoxFace::ZMax.index()] = Side::Open;
    let scheme = match s.vof.scheme {
        VofScheme::Isoadvector => Scheme::IsoAdvector,
        VofScheme::Plic => Scheme::Plic,
    };
    let vof = Settings {
        surface_tol: s.vof.surface_tolerance,
        max_courant: s.vof.max_courant + 1e-9,
        normals: match s.vof.normals {
            VofNormals::Elvira => NormalMethod::Elvira,
            VofNormals::Youngs => NormalMethod::Youngs,
        },
        ..Settings::default()
    };
    let mut stepper = Stepper::with_flow(thermal, law, terms, sides, scheme, vof).map_err(MeltFlowError::Flow)?;
    if let Some(sim) = stepper.flow_mut() {
        sim.debris_cells = s.flow.debris_cells;
        sim.speed_ceiling = s.flow.max_speed;
        sim.set_pressure_tolerance(s.flow.pressure_tolerance);
    }
    if s.flow.active_region {
        let active = ActiveRegion { margin_cells: s.flow.active_margin_cells as usize };
        stepper.set_active_region(active).map_err(MeltFlowError::Flow)?;
    }
    Ok(stepper)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_scenes_default_speed_bound_is_the_solvers() {
        let spec = crate::scene::flow::FlowSpec::default();
        assert_eq!(spec.max_speed, crate::native::melt::SPEED_CEILING_M_S);
    }

    #[test]
    fn the_scenes_pressure_tolerance_reaches_the_pressure_solve() {
        // flow-box.toml with the flow on the whole domain (its region is
        // built with the solver) and a tolerance of its own.
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/flow-box.toml");
        let text = std::fs::read_to_string(&path).expect("flow-box.toml")
            + "[flow]\nactive_region = false\npressure_tolerance = 2.5e-7\n";
        let scene = crate::scene::Scene::from_str_at(&text, &path).expect("valid scene");
        let plan = crate::pipeline::plan::Plan::new(&scene).expect("plan");
        let thickness = scene.spec.domain.substrate_thickness;
        let alpha = crate::pipeline::artifacts::AlphaField {
            grid: plan.grid,
            alpha: crate::geometry::substrate_alpha(&plan.grid, thickness),
            surface_height: thickness,
        };
        let thermal = crate::pipeline::melt::build_solver(&scene, &alpha, None).expect("thermal solver");
        let stepper = super::stepper(&scene, thermal, 1e-7).expect("stepper");
        let flow = stepper.flow().and_then(|f| f.flow()).expect("a whole-domain flow");
        assert_eq!(flow.tolerance, 2.5e-7);
    }

    #[test]
    fn the_scenes_default_pressure_tolerance_is_the_solvers() {
        let spec = crate::scene::flow::FlowSpec::default();
        assert_eq!(spec.pressure_tolerance, crate::native::flow::step::PRESSURE_TOLERANCE);
    }
}
