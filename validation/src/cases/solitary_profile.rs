//! Solitary-wave profile (VALIDATION.md section 2; the paper's Fig. 8).
//!
//! A Goring piston (eq. 19-21) makes a solitary wave of H/h = 0.3 on h = 0.1 m in a flat
//! tank with moving-particle walls. While the crest travels between about 0.7 and 1.3 m
//! from the paddle (away from the paddle, before the wave reaches the far wall at 2 m),
//! the surface is sampled by wave gauges one particle apart (METHOD.md section 9) and
//! compared with the analytic solitary waves (METHOD.md section 8):
//! - `crest_height_rel_error`: mean crest height over the window against the target H;
//! - `crest_speed_rel_error`: least-squares crest speed against the third-order celerity
//!   at the target height (`..._first_order` against `sqrt(g (h + H))`);
//! - `shape_l2_rel_error`: L2 difference over crest +- 2/k, third-order profile of the
//!   target height placed at the measured crest, relative to the profile's L2 norm
//!   (`..._first_order` against the first-order profile);
//! - `generated_h_over_h`: the measured height over the depth.
//!
//! The crest is the parabola vertex through the highest gauge and its two neighbours.

use mps_core::ParticleKind;
use mps_scene::build::Motion;
use mps_scene::format::DomainSpec;
use mps_scene::Scene;
use serde_json::json;

use crate::analytic::{SolitaryFirstOrder, SolitaryThirdOrder};
use crate::cases::{
    estimated_particle_steps, run_concurrently, scene_hash, CaseError, Context, Scheduled,
};
use crate::probes::{surface_elevation, surface_level};
use crate::report::{CaseReport, Check, Curve, CurveStyle, Figure, Limit, Table};
use crate::runner::run_prepared_with_threads;
use crate::tier::Tier;

/// Case name.
pub const NAME: &str = "solitary_profile";

const DEPTH: f64 = 0.1;
const EPS: f64 = 0.3;
const LENGTH: f64 = 2.0;
const G: f64 = 9.81;
const RHO: f64 = 1000.0;

/// The scene file (the geometry, the wave and the standard-tier setup).
pub const SCENE: &str = include_str!("../../scenes/solitary_profile.toml");

/// Start of the measurement window, s.
const WINDOW_START: f64 = 1.3;

/// Tolerances at the standard and paper tiers: crest height within 5%, crest
/// speed within 3%.
const TOL_HEIGHT: f64 = 0.05;
const TOL_SPEED: f64 = 0.03;

/// Resolution and end of the measurement window of a tier: `(l0, dt, end)`, with
/// `dt = 0.1 l0 / (1 m/s)`, a particle Courant number of 0.03 at the paddle's top speed
/// of 0.26 m/s. The smoke tier is the standard run (two minutes): at l0 = 0.01 m the
/// depth holds 10 particles and the crest travels 9% slow, and a shorter window leaves
/// the crest speed to the jitter of the crest position (+4.9% over 0.25 s).
fn setup(tier: Tier) -> (f64, f64, f64) {
    match tier {
        Tier::Smoke | Tier::Standard => (0.005, 5e-4, 1.9),
        Tier::Paper => (0.0025, 2.5e-4, 1.9),
    }
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Sample {
    time: f64,
    crest_x: f64,
    height: f64,
    /// The crest height read by gauges of the free surface ([`surface_level`]) at the
    /// same places (NaN in runs stored without it).
    #[serde(default = "nan")]
    height_of_surface: f64,
    profile: Vec<(f64, f64)>,
}

fn nan() -> f64 {
    f64::NAN
}

/// Crest position and height from gauge readings `(x, eta)` one spacing apart.
fn crest(profile: &[(f64, f64)]) -> (f64, f64) {
    let k = (0..profile.len())
        .max_by(|&a, &b| profile[a].1.total_cmp(&profile[b].1))
        .unwrap_or(0);
    if k == 0 || k + 1 >= profile.len() {
        return profile
            .get(k)
            .map_or((f64::NAN, f64::NAN), |&(x, e)| (x, e));
    }
    let ((x0, a), (_, b), (x2, c)) = (profile[k - 1], profile[k], profile[k + 1]);
    let h = 0.5 * (x2 - x0);
    let den = a - 2.0 * b + c;
    if den >= 0.0 {
        return (profile[k].0, b);
    }
    let s = 0.5 * (a - c) / den;
    (profile[k].0 + s * h, b - 0.25 * (a - c) * s)
}

/// One run's measurements.
#[derive(serde::Serialize, serde::Deserialize)]
struct Wave {
    samples: Vec<Sample>,
    pressure_field: Table,
    stats: crate::runner::RunStats,
    params: mps_core::params::Params,
    piston: mps_core::wavemaker::GoringPiston,
    mean_height: f64,
    /// [`Wave::mean_height`] by the gauges of the free surface.
    #[serde(default = "nan")]
    mean_height_of_surface: f64,
    slope: f64,
    shape3: f64,
    shape1: f64,
}

/// The model a wave runs with: the paper's (`refined_2019`, laminar), with SPS, with the
/// still-water options (docs/recommended-model.md), or the recommended preset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum WaveModel {
    Paper,
    Sps,
    SurfaceDistance,
    RelaxedDensity,
    BothOptions,
    /// The recommended preset, `recommended_2026`.
    Recommended,
}

/// Runs the wave at a tier's size with a model, and measures it.
fn run_wave(tier: Tier, model: WaveModel, threads: usize) -> Result<Wave, CaseError> {
    run_wave_with(tier, threads, |scene| match model {
        WaveModel::Paper => {}
        WaveModel::Sps => scene.model.turbulence = mps_scene::format::TurbulenceSpec::Sps,
        WaveModel::Recommended => scene.model.preset = mps_scene::format::Preset::Recommended2026,
        WaveModel::SurfaceDistance | WaveModel::RelaxedDensity | WaveModel::BothOptions => {
            use mps_scene::format::{ReferenceDensitySpec, SurfacePressureSpec};
            if model != WaveModel::RelaxedDensity {
                scene.model.surface_pressure = Some(SurfacePressureSpec::SurfaceDistance);
            }
            if model != WaveModel::SurfaceDistance {
                scene.model.reference_density = Some(ReferenceDensitySpec::Relaxed);
            }
        }
    })
}

/// Runs each model's wave with [`run_concurrently`] (keyed by model, tier and scene);
/// the results in the order of `models`.
fn run_waves(ctx: &Context, models: &[WaveModel]) -> Vec<Result<Wave, String>> {
    let tier = ctx.tier;
    let estimate = wave_scene(tier).map_or(0.0, |scene| estimated_particle_steps(&scene, None));
    let scheduled: Vec<Scheduled<WaveModel>> = models
        .iter()
        .map(|m| Scheduled {
            spec: m,
            key: format!("wave_{m:?}_{}_scene{:016x}", tier.name(), scene_hash(SCENE)),
            label: format!("{m:?}"),
            particle_steps: estimate,
        })
        .collect();
    run_concurrently(
        NAME,
        &scheduled,
        ctx,
        |&m, slot| run_wave(tier, m, slot.threads).map_err(|e| e.message),
        |w: &Wave| {
            format!(
                "crest {:.4} m in {:.0} s",
                w.mean_height, w.stats.wall_time_s
            )
        },
    )
    .0
}

/// The wave's measured figures, as the case reports them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaveErrors {
    /// Mean crest height over the window, relative to the target.
    pub crest_height_rel_error: f64,
    /// Crest speed relative to the third-order theory's celerity.
    pub crest_speed_rel_error: f64,
    /// L2 shape error against the third-order profile.
    pub shape_l2_rel_error: f64,
    /// Cost.
    pub stats: crate::runner::RunStats,
}

/// Runs the tier's wave with the scene changed by `change` (the ablation), on `threads`
/// solver threads, and measures it.
pub fn wave_errors(
    tier: Tier,
    threads: usize,
    change: impl FnOnce(&mut Scene),
) -> Result<WaveErrors, String> {
    let height = EPS * DEPTH;
    let third = SolitaryThirdOrder::new(DEPTH, height, G);
    let w = run_wave_with(tier, threads, change).map_err(|e| e.message)?;
    Ok(WaveErrors {
        crest_height_rel_error: (w.mean_height - height) / height,
        crest_speed_rel_error: (w.slope - third.celerity) / third.celerity,
        shape_l2_rel_error: w.shape3,
        stats: w.stats,
    })
}

/// Runs the tier's wave with the scene changed by `change`, and measures it.
/// The wave's scene at a tier's size, step and length, before a model's changes.
pub fn wave_scene(tier: Tier) -> Result<Scene, String> {
    let (l0, dt, end) = setup(tier);
    let mut scene = Scene::from_toml(SCENE).map_err(|e| format!("solitary_profile.toml: {e}"))?;
    scene.particles.size = l0;
    scene.time.dt = Some(dt);
    scene.time.end = end;
    scene.domain = Some(DomainSpec {
        min: [-0.5, -0.5 * l0],
        max: [LENGTH + 0.5 * l0, 1.0],
    });
    Ok(scene)
}

fn run_wave_with(
    tier: Tier,
    threads: usize,
    change: impl FnOnce(&mut Scene),
) -> Result<Wave, CaseError> {
    let err = |message: String| CaseError {
        case: NAME,
        message,
    };
    let (l0, dt, end) = setup(tier);
    let height = EPS * DEPTH;
    let mut scene = wave_scene(tier).map_err(err)?;
    change(&mut scene);
    let sim = scene.build().map_err(|e| err(e.to_string()))?;
    let mut state = sim.state.clone();
    let mut solver = sim.solver().map_err(|e| err(e.to_string()))?;
    let params = sim.params;
    let piston = match sim.drivers.first().map(|d| &d.motion) {
        Some(Motion::Goring(p)) if (p.height - height).abs() < 1e-12 => *p,
        _ => {
            return Err(err(format!(
                "the scene's paddle must be a Goring piston of H = {height} m"
            )))
        }
    };

    let third = SolitaryThirdOrder::new(DEPTH, height, G);
    let window_start = WINDOW_START;
    let first = SolitaryFirstOrder::new(DEPTH, height, G);
    let every = (0.05 / dt).round() as u64;
    let gauges: Vec<f64> = (0..(LENGTH / l0) as usize)
        .map(|i| (i as f64 + 0.5) * l0)
        .collect();
    let mut samples: Vec<Sample> = Vec::new();
    let mut pressure_field = Table::new("dynamic_pressure", &["x [m]", "y [m]", "value"]);
    let mid_time = 0.5 * (window_start + end);
    let stats = run_prepared_with_threads(
        threads,
        &mut solver,
        &mut state,
        end,
        |s, t| sim.prepare(s, t),
        |s, _| {
            if s.time + 0.5 * dt < window_start || s.steps % every != 0 {
                return;
            }
            let p = &s.particles;
            let profile: Vec<(f64, f64)> = gauges
                .iter()
                .filter_map(|&x| surface_elevation(p, x, l0, DEPTH).map(|e| (x, e)))
                .collect();
            let (crest_x, h) = crest(&profile);
            let of_surface: Vec<(f64, f64)> = gauges
                .iter()
                .filter_map(|&x| surface_level(p, x, 0.0, l0).map(|y| (x, y - DEPTH)))
                .collect();
            let (_, height_of_surface) = crest(&of_surface);
            if pressure_field.rows.is_empty() && s.time + 0.5 * dt >= mid_time {
                for i in p.indices_of(ParticleKind::Fluid) {
                    let x = p.position[i];
                    pressure_field.rows.push(vec![
                        x.x,
                        x.y,
                        p.pressure[i] - RHO * G * (DEPTH - x.y),
                    ]);
                }
            }
            samples.push(Sample {
                time: s.time,
                crest_x,
                height: h,
                height_of_surface,
                profile,
            });
        },
    )
    .map_err(|e| err(e.to_string()))?;
    if samples.len() < 3 {
        return Err(err(format!(
            "only {} surface samples in the window",
            samples.len()
        )));
    }

    let n = samples.len() as f64;
    let mean_height = samples.iter().map(|s| s.height).sum::<f64>() / n;
    let mean_height_of_surface = samples.iter().map(|s| s.height_of_surface).sum::<f64>() / n;
    let (tm, xm) = (
        samples.iter().map(|s| s.time).sum::<f64>() / n,
        samples.iter().map(|s| s.crest_x).sum::<f64>() / n,
    );
    let slope = samples
        .iter()
        .map(|s| (s.time - tm) * (s.crest_x - xm))
        .sum::<f64>()
        / samples.iter().map(|s| (s.time - tm).powi(2)).sum::<f64>();

    // Shape, averaged over the window's samples.
    let reach = 2.0 / first.wave_number;
    let (mut e3, mut e1) = (0.0, 0.0);
    for s in &samples {
        let (mut d3, mut d1, mut n3, mut n1) = (0.0, 0.0, 0.0, 0.0);
        for &(x, eta) in &s.profile {
            let xi = x - s.crest_x;
            if xi.abs() <= reach {
                let (a3, a1) = (third.elevation(xi), first.elevation(xi));
                d3 += (eta - a3).powi(2);
                n3 += a3 * a3;
                d1 += (eta - a1).powi(2);
                n1 += a1 * a1;
            }
        }
        e3 += (d3 / n3).sqrt();
        e1 += (d1 / n1).sqrt();
    }
    let (shape3, shape1) = (e3 / n, e1 / n);
    Ok(Wave {
        samples,
        pressure_field,
        stats,
        params,
        piston,
        mean_height,
        mean_height_of_surface,
        slope,
        shape3,
        shape1,
    })
}

/// Runs the case.
pub fn run(ctx: &Context) -> Result<CaseReport, CaseError> {
    let tier = ctx.tier;
    let (l0, _, end) = setup(tier);
    let height = EPS * DEPTH;
    let third = SolitaryThirdOrder::new(DEPTH, height, G);
    let first = SolitaryFirstOrder::new(DEPTH, height, G);
    let reach = 2.0 / first.wave_number;
    let window_start = WINDOW_START;
    let mid_time = 0.5 * (window_start + end);
    // The paper's wave; at the standard tier also the same wave with SPS; at the paper
    // tier also with the still-water options and the preset that carries them (they are
    // kept out of the standard tier to keep it within its hour: three runs, about
    // five minutes of the tier; the ablation runs two of them at the standard size).
    // Independent runs, several at a time.
    let models: &[WaveModel] = match tier {
        Tier::Smoke => &[WaveModel::Paper],
        Tier::Standard => &[WaveModel::Paper, WaveModel::Sps],
        Tier::Paper => &[
            WaveModel::Paper,
            WaveModel::Sps,
            WaveModel::SurfaceDistance,
            WaveModel::RelaxedDensity,
            WaveModel::BothOptions,
            WaveModel::Recommended,
        ],
    };
    let mut waves = run_waves(ctx, models).into_iter().map(|w| {
        Some(w.map_err(|message| CaseError {
            case: NAME,
            message,
        }))
    });
    let paper = waves
        .next()
        .flatten()
        .expect("the paper's wave is the first");
    let mut others = waves;
    let Wave {
        samples,
        pressure_field,
        stats,
        params,
        piston,
        mean_height,
        mean_height_of_surface,
        slope,
        shape3,
        shape1,
    } = paper?;
    let crest_height_rel_error = (mean_height - height) / height;
    let crest_speed_rel_error = (slope - third.celerity) / third.celerity;
    let crest_speed_rel_error_first = (slope - first.celerity) / first.celerity;
    // SPS where it should do nothing: the same wave with SPS on, at the
    // standard and paper tiers.
    let variant =
        |w: Option<Result<Wave, CaseError>>| -> Result<Option<serde_json::Value>, CaseError> {
            let Some(w) = w else { return Ok(None) };
            let w = w?;
            Ok(Some(json!({
                "crest_height_rel_error": (w.mean_height - height) / height,
                "crest_height_rel_error_of_surface": (w.mean_height_of_surface - height) / height,
                "crest_speed_rel_error": (w.slope - third.celerity) / third.celerity,
                "shape_l2_rel_error": w.shape3,
                "crest_height_change_m": w.mean_height - mean_height,
                "crest_speed_change_m_per_s": w.slope - slope,
                "wall_time_s": w.stats.wall_time_s,
                "particle_steps_per_s": w.stats.particle_steps_per_s,
                "mean_ppe_iterations": w.stats.mean_ppe_iterations,
            })))
        };
    let sps = variant(others.next().flatten())?;
    // The still-water options: the same wave; their errors are reported beside the paper's,
    // not judged.
    let surface_distance = variant(others.next().flatten())?;
    let relaxed_density = variant(others.next().flatten())?;
    let both_options = variant(others.next().flatten())?;
    let recommended = variant(others.next().flatten())?;

    let mid = &samples[samples.len() / 2];
    let mut profile = Table::new(
        "profile",
        &[
            "xi [m]",
            "eta/h simulated",
            "eta/h third order",
            "eta/h first order",
        ],
    );
    for &(x, eta) in &mid.profile {
        let xi = x - mid.crest_x;
        if xi.abs() <= 2.0 * reach {
            profile.rows.push(vec![
                xi,
                eta / DEPTH,
                third.elevation(xi) / DEPTH,
                first.elevation(xi) / DEPTH,
            ]);
        }
    }
    let mut crest_table = Table::new("crest", &["t [s]", "crest x [m]", "crest height [m]"]);
    for s in &samples {
        crest_table.rows.push(vec![s.time, s.crest_x, s.height]);
    }

    let (tol_h, tol_c) = (TOL_HEIGHT, TOL_SPEED);
    let source = "VALIDATION.md section 2 (standard tier)";
    let checks = vec![
        Check::new(
            "crest_height_rel_error",
            crest_height_rel_error,
            Limit::AbsAtMost(tol_h),
            source,
        ),
        Check::new(
            "crest_speed_rel_error",
            crest_speed_rel_error,
            Limit::AbsAtMost(tol_c),
            source,
        ),
    ];
    let metrics = json!({
        "case": NAME,
        "tier": tier.name(),
        "depth": DEPTH,
        "target_h_over_h": EPS,
        "generated_h_over_h": mean_height / DEPTH,
        "crest_height_rel_error": crest_height_rel_error,
        "crest_height_rel_error_of_surface": (mean_height_of_surface - height) / height,
        "crest_height_note": "judged on the top-particle gauges (METHOD.md section 9); _of_surface: the same crest read by gauges of the free surface (the fluid fraction's half crossing, scene-format measure = surface), reported",
        "crest_speed_m_per_s": slope,
        "crest_speed_rel_error": crest_speed_rel_error,
        "crest_speed_rel_error_first_order": crest_speed_rel_error_first,
        "shape_l2_rel_error": shape3,
        "shape_l2_rel_error_first_order": shape1,
        "samples": samples.len(),
        "window_s": [window_start, end],
        "l0": l0,
        "dt": stats.dt,
        "steps": stats.steps,
        "fluid_particles": stats.fluid_particles,
        "wall_time_s": stats.wall_time_s,
        "particle_steps_per_s": stats.particle_steps_per_s,
        "mean_ppe_iterations": stats.mean_ppe_iterations,
        "max_ppe_iterations": stats.max_ppe_iterations,
        "sps_on": sps,
        "surface_distance": surface_distance,
        "relaxed_density": relaxed_density,
        "surface_distance_relaxed_density": both_options,
        "recommended_2026": recommended,
        "paddle": {"theory": "boussinesq", "stroke_m": piston.stroke(), "duration_s": piston.duration()},
        "model": serde_json::to_value(params).expect("parameters serialise"),
    });
    let snapshot = vec![
        ("generated_h_over_h".to_string(), mean_height / DEPTH, 3),
        (
            "crest_height_rel_error".to_string(),
            crest_height_rel_error,
            3,
        ),
        (
            "crest_speed_rel_error".to_string(),
            crest_speed_rel_error,
            3,
        ),
        ("shape_l2_rel_error".to_string(), shape3, 3),
    ];
    let figures = vec![
        Figure::Lines {
            name: "profile".into(),
            title: format!(
                "Solitary wave H/h = {EPS}, t = {:.2} s, l0 = {l0} m",
                mid.time
            ),
            x_label: "x - x_crest [m]".into(),
            y_label: "eta / h".into(),
            x_log: false,
            y_log: false,
            y_range: None,
            curves: vec![
                Curve {
                    label: "MPS (refined, moving walls)".into(),
                    table: "profile".into(),
                    x: "xi [m]".into(),
                    y: "eta/h simulated".into(),
                    style: CurveStyle::Points,
                },
                Curve {
                    label: "third order (Grimshaw/Fenton)".into(),
                    table: "profile".into(),
                    x: "xi [m]".into(),
                    y: "eta/h third order".into(),
                    style: CurveStyle::Line,
                },
                Curve {
                    label: "first order (Boussinesq)".into(),
                    table: "profile".into(),
                    x: "xi [m]".into(),
                    y: "eta/h first order".into(),
                    style: CurveStyle::Dashed,
                },
            ],
            frame: None,
        },
        Figure::Fields {
            name: "dynamic_pressure".into(),
            title: format!("Dynamic pressure p - rho g (h - y) at t = {mid_time:.2} s"),
            value_label: "p_dyn [Pa]".into(),
            range: None,
            stacked: false,
            marker_size: 1.15 * l0,
            panels: vec![(
                "refined, moving-particle walls".into(),
                "dynamic_pressure".into(),
                "value".into(),
            )],
        },
    ];
    let mut summary = vec![crate::report::SummaryRow::of_run(
        &stats,
        format!("refined_mirror l0={l0}"),
        vec![
            ("crest_height_rel_error".into(), crest_height_rel_error),
            ("crest_speed_rel_error".into(), crest_speed_rel_error),
            ("shape_l2_rel_error".into(), shape3),
        ],
    )];
    for (label, v) in [
        ("refined_mirror + SPS", &sps),
        ("refined_mirror + surface distance", &surface_distance),
        ("refined_mirror + relaxed n0", &relaxed_density),
        (
            "refined_mirror + surface distance + relaxed n0",
            &both_options,
        ),
        ("recommended_2026", &recommended),
    ] {
        let Some(v) = v else { continue };
        let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
        summary.push(crate::report::SummaryRow {
            variant: format!("{label} l0={l0}"),
            errors: [
                "crest_height_rel_error",
                "crest_speed_rel_error",
                "shape_l2_rel_error",
            ]
            .iter()
            .map(|k| (k.to_string(), f(k)))
            .collect(),
            wall_time_s: f("wall_time_s"),
            particle_steps_per_s: f("particle_steps_per_s"),
            mean_ppe_iterations: f("mean_ppe_iterations"),
        });
    }
    Ok(CaseReport {
        case: NAME.into(),
        metrics,
        checks,
        tables: vec![profile, crest_table, pressure_field],
        figures,
        snapshot,
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::crest;

    #[test]
    fn crest_is_the_vertex_of_the_parabola_through_the_top_three_gauges() {
        let f = |x: f64| 1.0 - (x - 0.123).powi(2);
        let profile: Vec<(f64, f64)> = (0..30)
            .map(|i| (i as f64 * 0.01, f(i as f64 * 0.01)))
            .collect();
        let (x, h) = crest(&profile);
        assert!(
            (x - 0.123).abs() < 1e-9 && (h - 1.0).abs() < 1e-9,
            "{x} {h}"
        );
    }
}
