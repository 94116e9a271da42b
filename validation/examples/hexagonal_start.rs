//! The relaxed reference density with water that starts relaxed: the hexagonal
//! initial lattice (`particles.lattice = "hexagonal"`) against the square one, on the
//! hydrostatic tank (standard setup), the solitary wave and the vertical-wall run-up at
//! H/h = 0.3, l0 = 0.005 m. One run each, several at a time.
//!
//! `cargo run --release -p validation --example hexagonal_start`

use mps_scene::format::{LatticeSpec, ReferenceDensitySpec, SurfacePressureSpec};
use mps_scene::Scene;
use validation::analytic::su_mirie_runup;
use validation::cases::runup::{self, RunSpec};
use validation::cases::{hydrostatic, map_concurrently, runup_vertical_wall, solitary_profile};
use validation::Tier;

#[derive(Clone, Copy, Debug)]
struct Setup {
    hexagonal: bool,
    relaxed: bool,
    surface_distance: bool,
}

impl Setup {
    fn apply(self, scene: &mut Scene) {
        if self.hexagonal {
            scene.particles.lattice = LatticeSpec::Hexagonal;
        }
        if self.relaxed {
            scene.model.reference_density = Some(ReferenceDensitySpec::Relaxed);
        }
        if self.surface_distance {
            scene.model.surface_pressure = Some(SurfacePressureSpec::SurfaceDistance);
        }
    }
    fn label(self) -> String {
        format!(
            "{} lattice{}{}",
            if self.hexagonal {
                "hexagonal"
            } else {
                "square"
            },
            if self.relaxed { " + relaxed n0" } else { "" },
            if self.surface_distance {
                " + surface distance"
            } else {
                ""
            }
        )
    }
}

#[derive(Clone, Copy, Debug)]
enum Job {
    Hydrostatic(Setup),
    Solitary(Setup),
    Wall(Setup),
}

fn main() {
    let s = |hexagonal, relaxed, surface_distance| Setup {
        hexagonal,
        relaxed,
        surface_distance,
    };
    let jobs = [
        Job::Wall(s(true, true, false)),
        Job::Solitary(s(true, true, false)),
        Job::Hydrostatic(s(true, false, false)),
        Job::Hydrostatic(s(true, true, false)),
        Job::Hydrostatic(s(true, true, true)),
    ];
    let out = map_concurrently(&jobs, |job, threads| match *job {
        Job::Hydrostatic(setup) => {
            let tier = hydrostatic::Setup::of(Tier::Standard);
            let mut scene = hydrostatic::Variant::RefinedMirror.scene(tier)?;
            setup.apply(&mut scene);
            let r = hydrostatic::run_scene("hex", scene, tier, threads)?;
            let m = &r.metrics;
            Ok(format!(
                "hydrostatic, {}: P1 mean {:+.2}%, early {:+.2}%, osc {:.2}%, field RMS {:.2}%, packing {:+.1}%, column drop {:.2} l0, {:.0} s",
                setup.label(),
                100.0 * r.p1_mean_rel_error,
                100.0 * m["p1_early_rel_error"].as_f64().unwrap_or(f64::NAN),
                100.0 * r.p1_osc_rel_std,
                100.0 * r.field_rms_rel_error,
                100.0 * m["bulk_packing_change"].as_f64().unwrap_or(f64::NAN),
                m["column_top_drop_over_l0"].as_f64().unwrap_or(f64::NAN),
                r.stats.wall_time_s
            ))
        }
        Job::Solitary(setup) => {
            let w = solitary_profile::wave_errors(Tier::Standard, threads, |sc| setup.apply(sc))?;
            Ok(format!(
                "solitary, {}: crest height {:+.2}%, speed {:+.2}%, shape {:.3}, {:.0} s",
                setup.label(),
                100.0 * w.crest_height_rel_error,
                100.0 * w.crest_speed_rel_error,
                w.shape_l2_rel_error,
                w.stats.wall_time_s
            ))
        }
        Job::Wall(setup) => {
            let spec = RunSpec::mirror(0.3, 0.005);
            let r = runup::run_one_with(
                &runup_vertical_wall::TANK,
                &spec,
                &validation::checkpoints::Slot::threads(threads),
                |sc| setup.apply(sc),
            )?;
            Ok(format!(
                "vertical wall H/h 0.3 l0 0.005, {}: generated {:.4}, R/h {:.4} ({:+.1}% vs target, {:+.1}% vs generated), {:.0} s",
                setup.label(),
                r.generated,
                r.runup,
                100.0 * (r.runup / su_mirie_runup(0.3) - 1.0),
                100.0 * (r.runup / su_mirie_runup(r.generated) - 1.0),
                r.stats.wall_time_s
            ))
        }
    });
    for line in out {
        match line {
            Ok(l) => println!("{l}"),
            Err::<String, String>(e) => println!("FAILED: {e}"),
        }
    }
}
