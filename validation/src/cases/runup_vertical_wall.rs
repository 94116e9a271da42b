//! Solitary-wave run-up on a vertical wall and particle-size convergence (VALIDATION.md
//! section 3; the paper's Figs. 6, 7 and 9, Table 1).
//!
//! A Goring piston at x = 0 sends a solitary wave along a flat bed (h = 0.1 m) to a
//! vertical wall at L = 1.5 m (height Z = 0.3 m); walls are moving-particle walls and the
//! solver is the refined preset. Per run (H/h, l0):
//! - `generated_h_over_h`: the incident crest height at a gauge at L/2 (before the
//!   reflection returns there), over h;
//! - `runup_over_h`: the maximum run-up on the wall, R = max_t (z_tip + l0/2 - h), with
//!   z_tip the highest fluid particle within 1.5 l0 of the wall still connected to the
//!   water body (METHOD.md section 9);
//! - `film_runup_over_h`: the same with the top of the film at least one particle thick
//!   instead of the tip (docs/runup-measures.md). The tolerance judges the tip, the
//!   measure of METHOD.md section 9 and the paper's; the film measure is reported beside
//!   it, as the one a single particle ahead of the sheet cannot move;
//! - `reference_runup_over_h`: Su & Mirie (1980) at the generated height, and
//!   `rel_error` against it (`target_reference_runup_over_h` at the target height);
//! - `fluid_outside_domain`: fluid particles outside the tank after the run (must be 0).
//!
//! Convergence, per H/h with at least three sizes: observed order
//! `p = ln((f3 - f2) / (f2 - f1)) / ln 2` and Roache's GCI on the finest grid,
//! `1.25 |(f2 - f1) / f1| / (2^p - 1)`; NaN when the sequence is not monotone.

use mps_core::wavemaker::{GoringPiston, SolitaryTheory};
use mps_core::{ParticleKind, Vec2};
use mps_scene::format::{DomainSpec, PaddleSpec, Theory};
use mps_scene::Scene;
use serde_json::{json, Value};

use crate::analytic::su_mirie_runup;
use crate::cases::{fnv1a, CaseError, Context, RunStore};
use crate::probes::{runup_film, runup_tip, surface_elevation};
use crate::report::{CaseReport, Check, Curve, CurveStyle, Figure, Limit, Table};
use crate::runner::{run_prepared_with_threads, threads, RunStats};
use crate::tier::Tier;

/// Case name.
pub const NAME: &str = "runup_vertical_wall";

const DEPTH: f64 = 0.1;
const LENGTH: f64 = 1.5;
const WALL: f64 = 0.3;
const G: f64 = 9.81;

/// The scene file (the geometry and one run of the standard tier).
pub const SCENE: &str = include_str!("../../scenes/runup_vertical_wall.toml");
const HEIGHTS: [f64; 6] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
const SIZES: [f64; 4] = [0.01, 0.005, 0.0025, 0.00125];

/// Tolerance (issue #3): at the finest size run, run-up within 10% of the third-order
/// reference at the generated height, for H/h <= 0.3.
const TOL_RUNUP: f64 = 0.10;

/// The (H/h, l0) runs of a tier.
pub fn runs(tier: Tier) -> Vec<(f64, f64)> {
    match tier {
        Tier::Smoke => vec![(0.3, 0.01)],
        // Every height at l0 = 0.01 m; three sizes at H/h = 0.3; H/h = 0.1 and 0.2 at
        // 0.005 m, so that the tolerance (finest size run, H/h <= 0.3) is judged at a
        // size with 20 particles in the depth; and H/h = 0.6 at the finest size, the
        // stability test of issue #3.
        Tier::Standard => {
            let mut v: Vec<(f64, f64)> = HEIGHTS.iter().map(|&e| (e, 0.01)).collect();
            v.extend([
                (0.1, 0.005),
                (0.2, 0.005),
                (0.3, 0.005),
                (0.3, 0.0025),
                (0.6, 0.0025),
            ]);
            v
        }
        Tier::Paper => HEIGHTS
            .iter()
            .flat_map(|&e| SIZES.iter().map(move |&l| (e, l)))
            .collect(),
    }
}

/// One run's results.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunResult {
    /// Target H/h.
    pub eps: f64,
    /// Particle size.
    pub l0: f64,
    /// Incident crest height at the gauge over h.
    pub generated: f64,
    /// Maximum run-up over h (the sheet's tip, METHOD.md section 9).
    pub runup: f64,
    /// Maximum film run-up over h ([`crate::probes::runup_film`]).
    #[serde(default)]
    pub runup_film: f64,
    /// Fluid particles outside the tank at the end.
    pub outside: usize,
    /// Run-up time history: (t, R/h).
    pub history: Vec<(f64, f64)>,
    /// Cost.
    pub stats: RunStats,
}

/// Runs one (H/h, l0).
pub fn run_one(eps: f64, l0: f64, threads: usize) -> Result<RunResult, String> {
    run_one_with(eps, l0, threads, |_| {})
}

/// [`run_one`] with the solver parameters adjusted after the scene is built (for
/// sensitivity studies: `validation/examples/runup_sensitivity.rs`).
pub fn run_one_with(
    eps: f64,
    l0: f64,
    threads: usize,
    adjust: impl FnOnce(&mut mps_core::params::Params),
) -> Result<RunResult, String> {
    let dt = 0.1 * l0;
    let mut scene =
        Scene::from_toml(SCENE).map_err(|e| format!("runup_vertical_wall.toml: {e}"))?;
    scene.particles.size = l0;
    scene.time.dt = Some(dt);
    scene.domain = Some(DomainSpec {
        min: [-0.5, -0.5 * l0],
        max: [LENGTH + 0.5 * l0, 2.0 * WALL],
    });
    let motion = scene.walls[0]
        .motion
        .as_mut()
        .ok_or("the scene's tank has no paddle")?;
    motion.paddle = PaddleSpec::GoringPiston {
        height: eps * DEPTH,
        depth: DEPTH,
        theory: Theory::Boussinesq,
    };
    let piston = GoringPiston::new(DEPTH, eps * DEPTH, G, SolitaryTheory::Boussinesq)?;
    // The crest reaches the wall about (L + L_half) / c after the start; the run-up peaks
    // and the water falls back within half a second.
    let end = (LENGTH + piston.half_length) / piston.celerity + 0.5;
    scene.time.end = end;
    let mut sim = scene.build().map_err(|e| e.to_string())?;
    adjust(&mut sim.params);
    let mut state = sim.state.clone();
    let mut solver = sim.solver().map_err(|e| e.to_string())?;
    let wall_line = [Vec2::new(LENGTH, WALL), Vec2::new(LENGTH, 0.0)];
    let gauge = 0.5 * LENGTH;
    // The reflection returns to the gauge no earlier than (L + L_half + L / 2) / c.
    let incident_until = (LENGTH + piston.half_length + 0.5 * LENGTH) / piston.celerity;
    let (mut generated, mut runup, mut film) =
        (f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut history = Vec::new();
    let every = ((0.01 / dt).round() as u64).max(1);
    let stats = run_prepared_with_threads(
        threads,
        &mut solver,
        &mut state,
        end,
        |s, t| sim.prepare(s, t),
        |s, _| {
            let p = &s.particles;
            if s.time < incident_until {
                if let Some(e) = surface_elevation(p, gauge, l0, DEPTH) {
                    generated = generated.max(e);
                }
            }
            if s.steps % every == 0 {
                // Wall band 1.5 l0; links 1.5 l0; the body is the lower half of the water.
                if let Some(tip) = runup_tip(p, &wall_line, 1.5 * l0, 1.5 * l0, 0.5 * DEPTH) {
                    let r = (tip + 0.5 * l0 - DEPTH) / DEPTH;
                    runup = runup.max(r);
                    history.push((s.time, r));
                }
                if let Some(top) = runup_film(p, &wall_line, 1.5 * l0, 1.5 * l0, 0.5 * DEPTH, l0) {
                    film = film.max((top + 0.5 * l0 - DEPTH) / DEPTH);
                }
            }
        },
    )
    .map_err(|e| e.to_string())?;
    let p = &state.particles;
    let outside = p
        .indices_of(ParticleKind::Fluid)
        .filter(|&i| {
            let x = p.position[i];
            x.x < state.walls[0].polyline[1].x || x.x > LENGTH || x.y < 0.0
        })
        .count();
    Ok(RunResult {
        eps,
        l0,
        generated: generated / DEPTH,
        runup,
        runup_film: film,
        outside,
        history,
        stats,
    })
}

/// Runs every (H/h, l0), several at a time: the case's thread budget ([`threads`]) is
/// split into concurrent runs of one solver thread each (on 2 cores two single-thread runs
/// make 1.5 times the progress of one run on two threads, whose CG is sequential). The
/// finest runs start first, so the longest run sets the case's wall time. Results come
/// back in the order of `list`; each run is deterministic whatever its thread count.
/// Runs found in `store` (same H/h, l0 and scene file) are taken from it, and each run
/// that finishes is saved there. Returns the results, the number of concurrent runs and
/// the threads of each.
pub fn run_all(
    list: &[(f64, f64)],
    store: Option<&dyn RunStore>,
) -> (Vec<Result<RunResult, String>>, usize, usize) {
    let budget = threads();
    let concurrent = budget.min(list.len()).max(1);
    let per_run = (budget / concurrent).max(1);
    let mut order: Vec<usize> = (0..list.len()).collect();
    order.sort_by(|&a, &b| list[a].1.total_cmp(&list[b].1).then(a.cmp(&b)));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<Result<RunResult, String>>>> =
        list.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..concurrent {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                let Some(&i) = order.get(k) else { break };
                let (eps, l0) = list[i];
                let key = run_key(eps, l0);
                if let Some(r) = store
                    .and_then(|s| s.load(&key))
                    .and_then(|v| serde_json::from_value::<RunResult>(v).ok())
                {
                    eprintln!("[{NAME}] H/h = {eps}, l0 = {l0}: resumed from the stored run");
                    *slots[i]
                        .lock()
                        .expect("no worker panics while holding a slot") = Some(Ok(r));
                    continue;
                }
                let r = run_one(eps, l0, per_run);
                if let (Some(store), Ok(r)) = (store, &r) {
                    store.save(
                        &key,
                        &serde_json::to_value(r).expect("a run result serialises"),
                    );
                }
                // Progress for long tiers (the harness passes a case's stderr through).
                match &r {
                    Ok(r) => eprintln!(
                        "[{NAME}] H/h = {eps}, l0 = {l0}: R/h = {:.3} in {:.0} s ({} of {})",
                        r.runup,
                        r.stats.wall_time_s,
                        k + 1,
                        list.len()
                    ),
                    Err(e) => eprintln!("[{NAME}] H/h = {eps}, l0 = {l0} failed: {e}"),
                }
                *slots[i]
                    .lock()
                    .expect("no worker panics while holding a slot") = Some(r);
            });
        }
    });
    let results = slots
        .into_iter()
        .map(|m| {
            m.into_inner()
                .expect("no worker panicked")
                .expect("every run was taken by a worker")
        })
        .collect();
    (results, concurrent, per_run)
}

/// Key of a run in a [`RunStore`]: H/h, l0 and the hash of the scene file.
pub fn run_key(eps: f64, l0: f64) -> String {
    format!("eps{eps}_l0_{l0}_scene{:016x}", fnv1a(SCENE))
}

/// Observed order and GCI from three sizes (coarse to fine, ratio 2).
pub fn convergence(f_coarse: f64, f_mid: f64, f_fine: f64) -> (f64, f64) {
    let (e32, e21) = (f_coarse - f_mid, f_mid - f_fine);
    if e32 == 0.0 || e21 == 0.0 || e32.signum() != e21.signum() {
        return (f64::NAN, f64::NAN);
    }
    let p = (e32 / e21).ln() / 2f64.ln();
    let gci = 1.25 * (e21 / f_fine).abs() / (2f64.powf(p) - 1.0);
    (p, gci)
}

/// Runs the case.
pub fn run(ctx: &Context) -> Result<CaseReport, CaseError> {
    let tier = ctx.tier;
    let err = |message: String| CaseError {
        case: NAME,
        message,
    };
    let (results, concurrent, per_run) = run_all(&runs(tier), ctx.store);
    let results = results
        .into_iter()
        .zip(runs(tier))
        .map(|(r, (eps, l0))| r.map_err(|e| err(format!("H/h = {eps}, l0 = {l0}: {e}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let mut runs_json = Vec::new();
    let mut table = Table::new(
        "runs",
        &[
            "H/h target",
            "l0 [m]",
            "H/h generated",
            "R/h",
            "R/h film",
            "R/h Su-Mirie (generated)",
            "rel error",
            "wall time [s]",
            "particle-steps/s",
        ],
    );
    let mut checks = Vec::new();
    let mut snapshot = Vec::new();
    let mut summary = Vec::new();
    let mut histories = Vec::new();
    for r in &results {
        let reference = su_mirie_runup(r.generated);
        let rel = (r.runup - reference) / reference;
        runs_json.push(json!({
            "target_h_over_h": r.eps,
            "l0": r.l0,
            "runup_over_h": r.runup,
            "generated_h_over_h": r.generated,
            "reference_runup_over_h": reference,
            "target_reference_runup_over_h": su_mirie_runup(r.eps),
            "rel_error": rel,
            "film_runup_over_h": r.runup_film,
            "film_rel_error": (r.runup_film - reference) / reference,
            "fluid_outside_domain": r.outside,
            "fluid_particles": r.stats.fluid_particles,
            "dt": r.stats.dt,
            "steps": r.stats.steps,
            "wall_time_s": r.stats.wall_time_s,
            "particle_steps_per_s": r.stats.particle_steps_per_s,
            "mean_ppe_iterations": r.stats.mean_ppe_iterations,
            "max_ppe_iterations": r.stats.max_ppe_iterations,
        }));
        table.rows.push(vec![
            r.eps,
            r.l0,
            r.generated,
            r.runup,
            r.runup_film,
            reference,
            rel,
            r.stats.wall_time_s,
            r.stats.particle_steps_per_s,
        ]);
        let key = format!("eps{}_l0_{}", r.eps, r.l0);
        snapshot.push((format!("{key}.runup_over_h"), r.runup, 2));
        snapshot.push((format!("{key}.film_runup_over_h"), r.runup_film, 2));
        snapshot.push((format!("{key}.generated_h_over_h"), r.generated, 2));
        checks.push(Check::new(
            format!("runs[{key}].fluid_outside_domain"),
            r.outside as f64,
            Limit::AtMost(0.0),
            "issue #3 stability: no particle through a wall",
        ));
        summary.push(crate::report::SummaryRow::of_run(
            &r.stats,
            format!("H/h={} l0={}", r.eps, r.l0),
            vec![("rel_error".into(), rel)],
        ));
        let mut h = Table::new(format!("history_{key}"), &["t [s]", "R/h"]);
        h.rows = r.history.iter().map(|&(t, v)| vec![t, v]).collect();
        histories.push(h);
    }
    // Tolerance at the finest size run for each H/h <= 0.3 (standard and paper tiers).
    if tier != Tier::Smoke {
        for &eps in HEIGHTS.iter().filter(|&&e| e <= 0.3 + 1e-12) {
            let finest = results
                .iter()
                .filter(|r| (r.eps - eps).abs() < 1e-12)
                .min_by(|a, b| a.l0.total_cmp(&b.l0));
            if let Some(r) = finest {
                let reference = su_mirie_runup(r.generated);
                checks.push(Check::new(
                    format!("runs[eps{}_l0_{}].rel_error", r.eps, r.l0),
                    (r.runup - reference) / reference,
                    Limit::AbsAtMost(TOL_RUNUP),
                    "issue #3 / VALIDATION.md section 3 (finest size, H/h <= 0.3)",
                ));
            }
        }
    }
    let mut conv = Vec::<Value>::new();
    for &eps in &HEIGHTS {
        let mut rs: Vec<&RunResult> = results
            .iter()
            .filter(|r| (r.eps - eps).abs() < 1e-12)
            .collect();
        rs.sort_by(|a, b| b.l0.total_cmp(&a.l0));
        if rs.len() >= 3 {
            let n = rs.len();
            let (p, gci) = convergence(rs[n - 3].runup, rs[n - 2].runup, rs[n - 1].runup);
            conv.push(json!({"target_h_over_h": eps, "sizes": [rs[n - 3].l0, rs[n - 2].l0, rs[n - 1].l0], "observed_order": p, "gci_fine": gci}));
        }
    }
    let mut theory = Table::new("theory", &["H/h", "R/h Su-Mirie", "R/h linear 2 eps"]);
    for k in 0..=70 {
        let e = 0.01 * k as f64;
        theory.rows.push(vec![e, su_mirie_runup(e), 2.0 * e]);
    }
    let mut by_size = Vec::new();
    let mut sizes: Vec<f64> = results.iter().map(|r| r.l0).collect();
    sizes.sort_by(|a, b| b.total_cmp(a));
    sizes.dedup();
    for &l0 in &sizes {
        let mut t = Table::new(format!("runup_l0_{l0}"), &["H/h generated", "R/h"]);
        t.rows = results
            .iter()
            .filter(|r| r.l0 == l0)
            .map(|r| vec![r.generated, r.runup])
            .collect();
        by_size.push(t);
    }
    let mut cost = Table::new("cost", &["wall time [s]", "abs rel error"]);
    cost.rows = table
        .rows
        .iter()
        .map(|row| vec![row[7], row[6].abs()])
        .collect();
    let mut curves: Vec<Curve> = sizes
        .iter()
        .map(|l0| Curve {
            label: format!("MPS l0 = {l0} m"),
            table: format!("runup_l0_{l0}"),
            x: "H/h generated".into(),
            y: "R/h".into(),
            style: CurveStyle::Points,
        })
        .collect();
    curves.push(Curve {
        label: "Su & Mirie (1980), third order".into(),
        table: "theory".into(),
        x: "H/h".into(),
        y: "R/h Su-Mirie".into(),
        style: CurveStyle::Line,
    });
    curves.push(Curve {
        label: "linear, 2 H/h".into(),
        table: "theory".into(),
        x: "H/h".into(),
        y: "R/h linear 2 eps".into(),
        style: CurveStyle::Dashed,
    });
    let mut figures = vec![
        Figure::Lines {
            name: "runup_vs_height".into(),
            title: "Maximum run-up on a vertical wall (cf. paper Fig. 9)".into(),
            x_label: "H/h".into(),
            y_label: "R/h".into(),
            x_log: false,
            y_log: false,
            curves,
        },
        Figure::Lines {
            name: "speed_vs_error".into(),
            title: "Wall time against run-up error, one point per (H/h, l0)".into(),
            x_label: "wall time [s]".into(),
            y_label: "|R - R_Su-Mirie| / R_Su-Mirie".into(),
            x_log: true,
            y_log: true,
            curves: vec![Curve {
                label: "refined, moving walls".into(),
                table: "cost".into(),
                x: "wall time [s]".into(),
                y: "abs rel error".into(),
                style: CurveStyle::Points,
            }],
        },
    ];
    let mut per_eps_tables = Vec::new();
    for &eps in &HEIGHTS {
        let rows: Vec<Vec<f64>> = results
            .iter()
            .filter(|r| (r.eps - eps).abs() < 1e-12)
            .map(|r| vec![r.l0, r.runup])
            .collect();
        if rows.len() >= 2 {
            let mut t = Table::new(format!("convergence_eps_{eps}"), &["l0 [m]", "R/h"]);
            t.rows = rows;
            per_eps_tables.push(t);
        }
    }
    if !per_eps_tables.is_empty() {
        figures.push(Figure::Lines {
            name: "runup_vs_size".into(),
            title: "Run-up against particle size (cf. paper Fig. 7)".into(),
            x_label: "l0 [m]".into(),
            y_label: "R/h".into(),
            x_log: true,
            y_log: false,
            curves: per_eps_tables
                .iter()
                .map(|t| Curve {
                    label: t.name.replace("convergence_eps_", "H/h = "),
                    table: t.name.clone(),
                    x: "l0 [m]".into(),
                    y: "R/h".into(),
                    style: CurveStyle::LineAndPoints,
                })
                .collect(),
        });
    }
    let metrics = json!({"case": NAME, "tier": tier.name(), "runs": runs_json, "convergence": conv,
        "concurrent_runs": concurrent, "threads_per_run": per_run,
        "model": "refined_2019 with moving-particle walls (no-slip), Goring piston (Boussinesq)"});
    let mut tables = vec![table, theory, cost];
    tables.extend(by_size);
    tables.extend(per_eps_tables);
    tables.extend(histories);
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;
    use std::sync::Mutex;

    /// A store in memory.
    #[derive(Default)]
    struct Memory(Mutex<HashMap<String, serde_json::Value>>);

    impl RunStore for Memory {
        fn load(&self, key: &str) -> Option<serde_json::Value> {
            self.0.lock().unwrap().get(key).cloned()
        }
        fn save(&self, key: &str, value: &serde_json::Value) {
            self.0.lock().unwrap().insert(key.into(), value.clone());
        }
    }

    #[test]
    fn stored_runs_are_taken_from_the_store_and_not_rerun() {
        let stored = RunResult {
            eps: 0.3,
            l0: 0.01,
            generated: 0.25,
            runup: 0.5,
            runup_film: 0.45,
            outside: 0,
            history: vec![(1.0, 0.5)],
            stats: RunStats::default(),
        };
        let store = Memory::default();
        store.save(&run_key(0.3, 0.01), &serde_json::to_value(&stored).unwrap());
        // Were it run, this would take many seconds and give other numbers.
        let (results, _, _) = run_all(&[(0.3, 0.01)], Some(&store));
        assert_eq!(results[0].as_ref().unwrap(), &stored);
        // A changed scene or another run is not found.
        assert!(store.load(&run_key(0.3, 0.005)).is_none());
        assert!(run_key(0.3, 0.01).contains(&format!("{:016x}", fnv1a(SCENE))));
    }

    #[test]
    fn observed_order_of_a_second_order_sequence_is_two() {
        // f = 1 + h^2 at h = 4, 2, 1.
        let (p, gci) = convergence(17.0, 5.0, 2.0);
        assert!((p - 2.0).abs() < 1e-12);
        assert!((gci - 1.25 * 1.5 / 3.0).abs() < 1e-12);
        assert!(convergence(1.0, 2.0, 1.5).0.is_nan());
    }
}
