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

/// Build the flow solver around `thermal` when the scene names `flow`;
/// `dt` is the longest coupled step (the explicit limits), which sets the
/// viscosity cap and bounds every sub-step of a longer stage step.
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
        sim.max_substep_s = dt;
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
    /// The stepper of flow-box.toml with the flow on the whole domain (its
    /// region is built with the solver), `flow_keys` added to its `[flow]`
    /// table and the longest step `dt`, on the bare substrate; and its plan.
    fn flow_box_stepper(flow_keys: &str, dt: f64) -> (super::Stepper, crate::pipeline::plan::Plan) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/flow-box.toml");
        let text =
            std::fs::read_to_string(&path).expect("flow-box.toml") + "[flow]\nactive_region = false\n" + flow_keys;
        let scene = crate::scene::Scene::from_str_at(&text, &path).expect("valid scene");
        let plan = crate::pipeline::plan::Plan::new(&scene).expect("plan");
        let thickness = scene.spec.domain.substrate_thickness;
        let alpha = crate::pipeline::artifacts::AlphaField {
            grid: plan.grid,
            alpha: crate::geometry::substrate_alpha(&plan.grid, thickness),
            surface_height: thickness,
        };
        let thermal = crate::pipeline::melt::build_solver(&scene, &alpha, None).expect("thermal solver");
        (super::stepper(&scene, thermal, dt).expect("stepper"), plan)
    }

    #[test]
    fn the_scenes_default_speed_bound_is_the_solvers() {
        let spec = crate::scene::flow::FlowSpec::default();
        assert_eq!(spec.max_speed, crate::native::melt::SPEED_CEILING_M_S);
    }

    #[test]
    fn the_scenes_pressure_tolerance_reaches_the_pressure_solve() {
        // flow-box.toml with a tolerance of its own.
        let (stepper, _) = flow_box_stepper("pressure_tolerance = 2.5e-7\n", 1e-7);
        let flow = stepper.flow().and_then(|f| f.flow()).expect("a whole-domain flow");
        assert_eq!(flow.tolerance, 2.5e-7);
    }

    #[test]
    fn a_stage_step_of_four_limits_takes_four_sub_steps_at_rest_and_more_when_fast() {
        // flow-box.toml at rest, the whole domain flowing, its sub-steps
        // bounded by a limit of 1e-7 s: a stage step of four limits is four
        // sub-steps, also when round-off (as in a step split on a resume)
        // puts it a hair above four limits, not five; one of 3.5 limits is
        // four equal ones.
        let limit = 1.0e-7;
        let four = 4.0 * limit * (1.0 + 1e-13);
        let (mut stepper, plan) = flow_box_stepper("", limit);
        assert_eq!(stepper.flow().map(|f| f.max_substep_s), Some(limit));
        let off = crate::scene::scan::BeamState { position: [0.0; 2], power: 0.0, direction: [1.0, 0.0], speed: 0.0 };
        let implicit = crate::native::thermal::ImplicitSettings::default();
        let scheme = crate::scene::schema::TimeScheme::Explicit;
        let info = stepper.advance(scheme, four, &|_| off, &implicit).expect("a stage step");
        assert_eq!(info.substeps, 4);
        let info = stepper.advance(scheme, 3.5 * limit, &|_| off, &implicit).expect("a stage step");
        assert_eq!(info.substeps, 4);
        assert!((stepper.time() - four - 3.5 * limit).abs() < 1e-12 * limit);
        // A fast face (six sub-steps' worth at first; the projection then
        // spreads it): the Courant number, not the limit, sets the count.
        let h = plan.grid.cell_size;
        let max_courant = stepper.flow().map(|f| f.vof.max_courant).expect("flow");
        if let Some(f) = stepper.state.flow.as_mut() {
            f.velocity[0].iter_mut().for_each(|u| *u = 0.0);
            let mid = f.velocity[0].len() / 2;
            f.velocity[0][mid] = 6.0 * 0.8 * max_courant * h / four;
        }
        stepper.resume(stepper.state.clone()).expect("resumed");
        let info = stepper.advance(scheme, four, &|_| off, &implicit).expect("a stage step");
        assert!(info.substeps > 4, "{} sub-steps", info.substeps);
    }

    #[test]
    fn the_scenes_default_pressure_tolerance_is_the_solvers() {
        let spec = crate::scene::flow::FlowSpec::default();
        assert_eq!(spec.pressure_tolerance, crate::native::flow::step::PRESSURE_TOLERANCE);
    }
}
