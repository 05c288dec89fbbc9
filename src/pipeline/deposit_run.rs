//! Running a [`DepositPlan`] on a backend (LIGGGHTS or the native DEM) and
//! summarising the result with the same metrics for both.

use super::artifacts::ParticleBed;
use super::deposit::{self, BedMetrics, DepositPlan, DepositSummary, FloorGeometry};
use super::recoat::RecoatSummary;
use crate::engines::liggghts::{DepositProgress, LiggghtsError, SettleStats};
use crate::geometry::bed::PackingBin;
use crate::geometry::powder::sphere_volume;
use crate::mesh::triangle::Tri;
use crate::native::dem::{DemError, DemParams, DemSystem, Wall};
use crate::scene::schema::DepositBackend;
use crate::scene::Scene;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// A settled bed and how it was reached.
#[derive(Debug, Clone)]
pub struct DepositRun {
    pub backend: DepositBackend,
    pub bed: ParticleBed,
    pub stats: SettleStats,
    /// Where the dosed particles went, for a recoated layer.
    pub recoat: Option<RecoatSummary>,
}

/// Why a native deposition stopped.
#[derive(Debug, thiserror::Error)]
pub enum NativeDepositError {
    #[error("{stage}: {source}")]
    Dem {
        stage: String,
        #[source]
        source: DemError,
    },
    #[error(
        "{stage}: not settled after {time_s:e} s (deposit.max_time): the fastest particle moves at \
         {max_speed:e} m/s, above deposit.settle_speed = {settle_speed:e} m/s"
    )]
    NotSettled { stage: String, time_s: f64, max_speed: f64, settle_speed: f64, bed: Box<ParticleBed> },
    #[error(
        "{stage}: a particle speed became NaN or infinite at step {step}: the DEM step is too large for the \
         contacts (lower deposit.rayleigh_fraction or deposit.dt)"
    )]
    BlowUp { stage: String, step: u64 },
    #[error("{stage}: interrupted at {time_s:e} s simulated (no checkpoint: the stage restarts on --resume)")]
    Interrupted { stage: String, time_s: f64 },
}

/// Either backend's failure.
#[derive(Debug, thiserror::Error)]
pub enum DepositError {
    #[error(transparent)]
    Liggghts(#[from] LiggghtsError),
    #[error(transparent)]
    Native(#[from] NativeDepositError),
}

impl DepositError {
    /// Whether it stopped on Ctrl-C / SIGTERM.
    pub fn is_interrupted(&self) -> bool {
        match self {
            DepositError::Native(NativeDepositError::Interrupted { .. }) => true,
            DepositError::Liggghts(LiggghtsError::Run(e)) => {
                matches!(**e, crate::engines::runner::EngineError::Cancelled { .. })
            }
            _ => false,
        }
    }
}

/// The floor triangles plus their periodic images that come within `margin`
/// (m) of the box in x and y: a particle over a periodic side then sees the
/// floor continue across it, as it does in the melt grid.
pub fn periodic_images(triangles: &[Tri], lx: f64, ly: f64, margin: f64) -> Vec<Tri> {
    let mut out = triangles.to_vec();
    for sx in [-1.0, 0.0, 1.0] {
        for sy in [-1.0, 0.0, 1.0] {
            if sx == 0.0 && sy == 0.0 {
                continue;
            }
            for t in triangles {
                let moved = t.map(|p| [p[0] + sx * lx, p[1] + sy * ly, p[2]]);
                let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                for p in &moved {
                    for a in 0..2 {
                        lo[a] = lo[a].min(p[a]);
                        hi[a] = hi[a].max(p[a]);
                    }
                }
                if hi[0] >= -margin && lo[0] <= lx + margin && hi[1] >= -margin && lo[1] <= ly + margin {
                    out.push(moved);
                }
            }
        }
    }
    out
}

/// The native DEM's parameters from the scene and plan (the same values the
/// LIGGGHTS input gets).
pub fn dem_params(scene: &Scene, plan: &DepositPlan) -> DemParams {
    let d = &scene.spec.deposit;
    let d_min = plan.cloud.radii.iter().cloned().fold(f64::INFINITY, f64::min) * 2.0;
    DemParams {
        young_modulus: d.young_modulus,
        poisson_ratio: d.poisson_ratio,
        restitution: d.restitution,
        friction: d.friction,
        rolling_friction: d.rolling_friction,
        rolling_model: d.rolling_model,
        rolling_damping: d.rolling_damping,
        density: plan.density,
        gravity: [0.0, 0.0, -deposit::GRAVITY],
        dt: plan.dt_s,
        skin: 0.5 * d_min,
        drag: d
            .drag
            .as_ref()
            .map(|g| (g.law, scene.material.gas.density, scene.material.gas.viscosity, g.gas_velocity)),
    }
}

/// Settle the plan's cloud with the native DEM: `check_steps` at a time
/// until every particle is slower than `settle_speed` after the cloud's fall
/// time, as the LIGGGHTS input does.
pub fn run_native(
    scene: &Scene,
    plan: &DepositPlan,
    cancel: &AtomicBool,
    mut progress: impl FnMut(DepositProgress),
) -> Result<DepositRun, NativeDepositError> {
    let stage = format!("layer {}, deposit (native)", plan.layer);
    let d = &scene.spec.deposit;
    let margin = 2.0 * plan.cloud.radii.iter().cloned().fold(0.0, f64::max);
    let mut walls = match (&plan.floor, &plan.recoat) {
        (FloorGeometry::Plate { z }, _) => vec![Wall::PlaneZ { z: *z }],
        (FloorGeometry::Mesh { triangles, .. }, None) => {
            vec![Wall::Mesh { triangles: periodic_images(triangles, plan.lx, plan.ly, margin) }]
        }
        (FloorGeometry::Mesh { triangles, .. }, Some(rc)) => {
            vec![Wall::Mesh { triangles: rc.floor_triangles(triangles, plan.lx, plan.ly, margin) }]
        }
    };
    let dem_lx = match &plan.recoat {
        Some(rc) => {
            walls.push(Wall::Recoater { shape: rc.shape, path: rc.path });
            rc.dem_lx
        }
        None => plan.lx,
    };
    let v0 = vec![[0.0, 0.0, -d.drop_speed]; plan.cloud.radii.len()];
    let t0 = Instant::now();
    let mut sys =
        DemSystem::new(dem_params(scene, plan), dem_lx, plan.ly, &plan.cloud.centres, &plan.cloud.radii, &v0, walls)
            .map_err(|source| NativeDepositError::Dem { stage: stage.clone(), source })?;
    let bed_of = |sys: &DemSystem| ParticleBed {
        centres: sys.positions().to_vec(),
        radii: sys.radii().to_vec(),
        velocities: sys.velocities().to_vec(),
    };
    let mut excess = (0usize, 0.0f64);
    // A particle this far below the lowest floor has fallen through it.
    let z_lost = plan.floor.bottom().min(plan.recoat.as_ref().map_or(f64::INFINITY, |rc| rc.z_base)) - 2.0 * margin;
    let mut lost = 0usize;
    let mut particle_steps = 0u64;
    loop {
        particle_steps += sys.radii().len() as u64 * plan.check_steps;
        sys.run(plan.check_steps);
        if let Some(rc) = &plan.recoat {
            // Over the far end of the floor: gone (the overflow). Fallen
            // through the floor: gone too, counted apart.
            let fell = sys.positions().iter().filter(|c| c[2] < z_lost).count();
            if fell > 0 {
                tracing::warn!(layer = plan.layer, fell, "particles fell through the floor and were removed");
                lost += fell;
            }
            let keep: Vec<bool> = sys.positions().iter().map(|c| c[0] <= rc.x_far && c[2] >= z_lost).collect();
            excess.1 += sys.radii().iter().zip(&keep).filter(|(_, &k)| !k).map(|(&r, _)| sphere_volume(r)).sum::<f64>();
            excess.0 += sys.retain(&keep);
        }
        let (t, vmax) = (sys.time(), sys.max_speed());
        progress(DepositProgress {
            step: sys.steps(),
            time_s: t,
            atoms: sys.radii().len() as u64,
            max_speed: vmax,
            kinetic_energy_j: sys.kinetic_energy(),
        });
        if cancel.load(Ordering::SeqCst) {
            return Err(NativeDepositError::Interrupted { stage, time_s: t });
        }
        if !vmax.is_finite() {
            return Err(NativeDepositError::BlowUp { stage, step: sys.steps() });
        }
        if t >= d.max_time {
            return Err(NativeDepositError::NotSettled {
                stage,
                time_s: t,
                max_speed: vmax,
                settle_speed: d.settle_speed,
                bed: Box::new(bed_of(&sys)),
            });
        }
        if vmax <= d.settle_speed && t >= plan.min_time_s {
            break;
        }
    }
    let (bed, recoat) = match &plan.recoat {
        Some(rc) => {
            let (bed, mut summary) =
                rc.split(plan.lx, plan.ly, sys.positions(), sys.radii(), sys.velocities(), &plan.cloud.radii, excess);
            summary.fell_through_particles = lost;
            (bed, Some(summary))
        }
        None => (bed_of(&sys), None),
    };
    Ok(DepositRun {
        backend: DepositBackend::Native,
        bed,
        recoat,
        stats: SettleStats {
            steps: sys.steps(),
            particle_steps,
            time_s: sys.time(),
            max_speed: sys.max_speed(),
            kinetic_energy_j: sys.kinetic_energy(),
            rotational_energy_j: sys.rotational_energy(),
            wall_time_s: t0.elapsed().as_secs_f64(),
            processes: rayon::current_num_threads() as u32,
        },
    })
}

/// Run the plan on `backend` (`case_dir` holds the LIGGGHTS case).
pub fn run_backend(
    scene: &Scene,
    plan: &DepositPlan,
    backend: DepositBackend,
    case_dir: &Path,
    cancel: &AtomicBool,
    progress: impl FnMut(DepositProgress) + Send,
) -> Result<DepositRun, DepositError> {
    match backend {
        DepositBackend::Native => Ok(run_native(scene, plan, cancel, progress)?),
        DepositBackend::Liggghts => {
            let (bed, run) = deposit::run_liggghts(scene, plan, case_dir, cancel, progress)?;
            let Some(rc) = &plan.recoat else {
                return Ok(DepositRun { backend, bed, stats: run.stats, recoat: None });
            };
            // Dump ids are 1-based data-file order; the missing ones were
            // deleted past the far end.
            let radii = &plan.cloud.radii;
            let mut present = vec![false; radii.len()];
            for p in &run.particles {
                if let Some(slot) = (p.id as usize).checked_sub(1).and_then(|i| present.get_mut(i)) {
                    *slot = true;
                }
            }
            let excess = present
                .iter()
                .zip(radii)
                .filter(|(p, _)| !**p)
                .fold((0usize, 0.0f64), |(n, v), (_, &r)| (n + 1, v + sphere_volume(r)));
            let (bed, summary) = rc.split(plan.lx, plan.ly, &bed.centres, &bed.radii, &bed.velocities, radii, excess);
            Ok(DepositRun { backend, bed, stats: run.stats, recoat: Some(summary) })
        }
    }
}

/// The summary, packing profile and top heights of a finished run.
pub fn summarize(scene: &Scene, plan: &DepositPlan, run: &DepositRun) -> (DepositSummary, Vec<PackingBin>, Vec<f64>) {
    let (metrics, profile, tops): (BedMetrics, _, _) = deposit::measure_bed(&run.bed, plan);
    let st = &run.stats;
    let summary = DepositSummary {
        backend: match run.backend {
            DepositBackend::Native => "native".into(),
            DepositBackend::Liggghts => "liggghts".into(),
        },
        layer: plan.layer,
        particles: metrics.particles,
        dt_s: plan.dt_s,
        rayleigh_time_s: plan.rayleigh_time_s,
        young_modulus_pa: scene.spec.deposit.young_modulus,
        steps: st.steps,
        simulated_time_s: st.time_s,
        max_speed_m_per_s: st.max_speed,
        kinetic_energy_j: st.kinetic_energy_j,
        rotational_energy_j: st.rotational_energy_j,
        wall_time_s: st.wall_time_s,
        particle_steps_per_s: st.particle_steps as f64 / st.wall_time_s.max(1e-9),
        processes: st.processes,
        packing_fraction: metrics.packing_fraction,
        mean_top_height_m: metrics.mean_top_height_m,
        coordination_number: metrics.coordination_number,
        max_overlap_rel: metrics.max_overlap_rel,
        max_floor_overlap_rel: metrics.max_floor_overlap_rel,
        segregation_index: metrics.segregation_index,
        below_floor: metrics.below_floor,
        size_ks_distance: metrics.size_ks_distance,
        recoat: run.recoat.clone(),
        metrics,
    };
    (summary, profile, tops)
}
