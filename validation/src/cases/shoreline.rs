//! A beach with a shoreline never stops a run (issue #10, section 4): a solitary wave
//! (H/h = 0.3) breaks on a plane 1:20 beach, runs up and back down, in both wall treatments
//! (`validation/scenes/beach_1_20.toml`).
//!
//! Before session 5 this scene stopped: with mirror walls at the still-water shoreline (a
//! wedge tip of one or two particles that the slope's ghosts made look interior, so a
//! stranded cluster and a singular pressure equation, or a pressure spike that threw a
//! particle off the beach), with fixed-particle walls when a particle fell between the
//! lattice points of the staircase and out below the bed. Per run: the run-up (tip and
//! film) and run-down on the beach, the fastest particle, the particles put back by the
//! wall guards and those of small stranded clusters solved as free surface, the fluid
//! behind the beach at the end, and the cost.
//!
//! Checks: the run completes (a failed run fails the case with its error), no fluid
//! behind the beach or the paddle, no particle faster than 3 m/s (the crest moves at
//! sqrt(g (h + H)) = 1.13 m/s; a breaking bore and its run-up tongue at about twice that),
//! and the wave climbs the beach by more than a particle size.

use mps_scene::format::WallTreatment;
use serde_json::json;

use crate::cases::runup::{self, Tank};
use crate::cases::{CaseError, Context};
use crate::report::{CaseReport, Check, Curve, CurveStyle, Figure, Limit, SummaryRow, Table};
use crate::tier::Tier;

/// Case name.
pub const NAME: &str = "shoreline";

/// The scene.
pub const SCENE: &str = include_str!("../../scenes/beach_1_20.toml");

const EPS: f64 = 0.3;

/// The beach: the run ends 6 s after the start (the crest reaches the toe at about
/// 1.15 s; the run-up peaks near 4 s).
pub const TANK: Tank = Tank {
    case: NAME,
    scene: SCENE,
    toe: 0.5,
    line: [[6.5, 0.3], [0.5, 0.0]],
    after_toe: 4.85,
    peak_frame_from_x: None,
};

/// Particle sizes of a tier.
pub fn sizes(tier: Tier) -> &'static [f64] {
    match tier {
        Tier::Smoke | Tier::Standard => &[0.01],
        Tier::Paper => &[0.01, 0.005],
    }
}

/// Runs the case.
pub fn run(ctx: &Context) -> Result<CaseReport, CaseError> {
    let tier = ctx.tier;
    let order = [WallTreatment::Mirror, WallTreatment::FixedParticles];
    let list = runup::both_walls(EPS, sizes(tier), order);
    let (all, concurrent, per_run) = runup::run_all_or_fail(&TANK, &list, ctx.store, NAME)?;
    let mut checks = Vec::new();
    let mut snapshot = Vec::new();
    let mut summary = Vec::new();
    let mut tables = Vec::new();
    let mut curves = Vec::new();
    let mut runs_json = Vec::new();
    for (r, spec) in all.iter().zip(&list) {
        let key = spec.label();
        runs_json.push(runup::with_cost(
            json!({
                "walls": r.walls, "l0": r.l0, "target_h_over_h": r.eps,
                "generated_h_over_h": r.generated,
                "runup_over_h": r.runup, "film_runup_over_h": r.runup_film,
                "rundown_over_h": r.rundown, "time_of_max_runup_s": r.time_of_max,
                "max_speed_m_per_s": r.max_speed,
                "wall_corrections": r.wall_corrections,
                "stranded_cluster_particles_released": r.stranded_released,
                "collisions": r.collisions,
                "fluid_behind_walls": r.outside,
            }),
            &r.stats,
        ));
        // The run-up of this breaking wave at these sizes is decided by round-off (moving
        // the domain box, and so the neighbour-search cells, took the mirror run's R/h from
        // 0.31 to 0.21 at l0 = 0.01 m): it is reported, not snapshotted. The generated
        // wave, before it breaks, and the particles behind the walls are.
        snapshot.push((format!("{key}.generated_h_over_h"), r.generated, 2));
        snapshot.push((format!("{key}.fluid_behind_walls"), r.outside as f64, 0));
        let source = "issue #10 section 4: a beach with a shoreline runs to the end";
        checks.push(Check::new(
            format!("runs[{key}].fluid_behind_walls"),
            r.outside as f64,
            Limit::AtMost(0.0),
            source,
        ));
        checks.push(Check::new(
            format!("runs[{key}].max_speed_m_per_s"),
            r.max_speed,
            Limit::AtMost(3.0),
            "no particle thrown off: about 2.6 times the crest speed 1.13 m/s",
        ));
        checks.push(Check::new(
            format!("runs[{key}].runup_over_h"),
            r.runup,
            Limit::AtLeast(r.l0 / runup::DEPTH),
            "the wave climbs the beach by more than a particle size",
        ));
        summary.push(SummaryRow::of_run(
            &r.stats,
            format!("{} l0={}", r.walls, r.l0),
            vec![("runup_over_h".into(), r.runup)],
        ));
        let name = format!("history_{key}");
        let mut h = Table::new(&name, &["t [s]", "R/h", "R/h film"]);
        h.rows = r.history.iter().map(|&(t, v, f)| vec![t, v, f]).collect();
        tables.push(h);
        curves.push(Curve {
            label: format!("{} walls, l0 = {} m", r.walls, r.l0),
            table: name,
            x: "t [s]".into(),
            y: "R/h".into(),
            style: CurveStyle::Line,
        });
    }
    let figures = vec![Figure::Lines {
        name: "runup_history".into(),
        title: "Tip of the water on a 1:20 beach (H/h = 0.3): run-up and run-down".into(),
        x_label: "t [s]".into(),
        y_label: "(z_tip - h) / h".into(),
        x_log: false,
        y_log: false,
        y_range: None,
        curves,
    }];
    let metrics = json!({"case": NAME, "tier": tier.name(), "h_over_h": EPS, "beach_slope": "1:20",
        "model": "refined_2019, Goring piston (Boussinesq); both wall treatments",
        "runs": runs_json, "concurrent_runs": concurrent, "threads_per_run": per_run});
    Ok(CaseReport {
        case: NAME.into(),
        metrics,
        checks,
        tables,
        figures,
        snapshot,
        summary,
    })
}
