//! Wave gauges in still water: a gauge by volume (`measure = "volume"`) and a gauge of the
//! free surface (`measure = "surface"`, the fluid fraction's half crossing) read the still
//! level within 0.05 l0 r.m.s. (the target set for a gauge that reads the free surface
//! rather than the top particle), at two sizes; the top-particle gauge beside them is
//! printed for comparison.

use mps_scene::format::{GaugeMeasureSpec, ProbeSpec};
use validation::runner::run_with_threads;

const SCENE: &str = include_str!("../scenes/runup_vertical_wall.toml");

/// Still water's largest acceptable r.m.s. reading of a gauge by volume or of the surface,
/// over l0.
const STILL_RMS_OVER_L0: f64 = 0.05;

/// The measures compared, in the order of [`still_readings`]'s readings.
const MEASURES: [(GaugeMeasureSpec, &str); 3] = [
    (GaugeMeasureSpec::Top, "top"),
    (GaugeMeasureSpec::Volume, "volume"),
    (GaugeMeasureSpec::Surface, "surface"),
];

/// When the tank's surface has settled, seconds: the surface layer rises by about 0.17 l0
/// over the first 0.5 s and stays (the first second's readings at 0.02 m: 0.10, 0.14, 0.16,
/// 0.17, 0.18, 0.18 l0 by the top particle at 0.1 s intervals).
const SETTLED: f64 = 0.5;

/// One gauge measure's readings in still water, over l0.
#[derive(Debug)]
struct Still {
    /// R.m.s. reading against the still level, over the whole second.
    rms: f64,
    /// Mean reading once settled (from [`SETTLED`]).
    settled_mean: f64,
    /// R.m.s. about that mean, once settled.
    settled_rms: f64,
}

/// The readings, over l0, of gauges at six places in the run-up tank's still water
/// (walls held, one second) at `l0`: one per measure of [`MEASURES`].
fn still_readings(l0: f64) -> [Still; 3] {
    let mut scene = mps_scene::Scene::from_toml(SCENE).unwrap();
    let ratio = l0 / scene.particles.size;
    scene.particles.size = l0;
    scene.time.dt = scene.time.dt.map(|dt| dt * ratio);
    scene.time.end = 1.0;
    if let Some(d) = &mut scene.domain {
        d.min[1] = d.min[1].min(-0.5 * l0);
    }
    scene.probes.clear();
    for (k, x) in [0.3, 0.5, 0.7, 0.9, 1.1, 1.3].iter().enumerate() {
        for (measure, tag) in MEASURES {
            scene.probes.push(ProbeSpec::WaveGauge {
                name: format!("{tag}{k}"),
                x: *x,
                still_level: None,
                // The top-particle gauge over a strip of one l0 each side, as the composite
                // beach's gauges read (half an l0 can hold no particle at 0.02 m).
                half_width_over_l0: (measure == GaugeMeasureSpec::Top).then_some(1.0),
                measure,
            });
        }
    }
    let sim = scene.build().unwrap();
    let mut state = sim.state.clone();
    let mut solver = sim.solver().unwrap();
    // Per measure: (all readings, settled readings).
    let mut readings: [(Vec<f64>, Vec<f64>); 3] = Default::default();
    run_with_threads(1, &mut solver, &mut state, sim.end_time, |s, _| {
        let v = sim.measure(&s.particles);
        for gauge in v.chunks(MEASURES.len()) {
            for (r, &value) in readings.iter_mut().zip(gauge) {
                r.0.push(value / l0);
                if s.time >= SETTLED {
                    r.1.push(value / l0);
                }
            }
        }
    })
    .unwrap();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let rms_about =
        |v: &[f64], m: f64| mean(&v.iter().map(|x| (x - m).powi(2)).collect::<Vec<_>>()).sqrt();
    readings.map(|(all, settled)| {
        let settled_mean = mean(&settled);
        Still {
            rms: rms_about(&all, 0.0),
            settled_mean,
            settled_rms: rms_about(&settled, settled_mean),
        }
    })
}

/// A gauge by volume reads its start (the particles do not leave the strip); the surface
/// gauge, once the tank has settled, holds its level within [`STILL_RMS_OVER_L0`] and reads
/// the top of the particles as the top-particle gauge does (the water's rise that the
/// volume cannot see) within the same bound.
#[test]
fn gauges_by_volume_and_of_the_surface_read_still_water_within_a_twentieth_of_a_particle() {
    for l0 in [0.02, 0.01, 0.005] {
        let [top, volume, surface] = still_readings(l0);
        eprintln!("still water, l0 = {l0} m, over l0:\n  top {top:?}\n  volume {volume:?}\n  surface {surface:?}");
        assert!(
            volume.rms < STILL_RMS_OVER_L0,
            "l0 = {l0}: the gauge by volume reads {:.4} l0 r.m.s. in still water",
            volume.rms
        );
        assert!(
            surface.settled_rms < STILL_RMS_OVER_L0,
            "l0 = {l0}: the surface gauge moves by {:.4} l0 r.m.s. in settled still water",
            surface.settled_rms
        );
        let gap = surface.settled_mean - top.settled_mean;
        assert!(
            gap.abs() < STILL_RMS_OVER_L0,
            "l0 = {l0}: the surface gauge reads {gap:.4} l0 from the top particle's level"
        );
    }
}
