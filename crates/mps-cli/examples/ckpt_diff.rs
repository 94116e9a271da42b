//! Compares the states of two checkpoints particle by particle: the largest position,
//! velocity and pressure differences and where they are (two builds, or two runs, that
//! should agree).
//!
//! `cargo run --release -p mps-cli --example ckpt_diff -- A.ckpt B.ckpt`

use mps_cli::checkpoint::Checkpoint;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let read = |p: &str| {
        Checkpoint::decode(&std::fs::read(p).unwrap_or_else(|e| panic!("{p}: {e}")))
            .unwrap_or_else(|e| panic!("{p}: {e}"))
    };
    let (a, b) = (read(&args[0]), read(&args[1]));
    let (p, q) = (&a.state.particles, &b.state.particles);
    assert_eq!(p.len(), q.len(), "particle counts differ");
    let mut worst: Vec<(f64, usize)> = (0..p.len())
        .map(|i| ((p.position[i] - q.position[i]).norm(), i))
        .collect();
    worst.sort_by(|x, y| y.0.total_cmp(&x.0));
    let dp = (0..p.len())
        .map(|i| (p.pressure[i] - q.pressure[i]).abs())
        .fold(0.0, f64::max);
    let dv = (0..p.len())
        .map(|i| (p.velocity[i] - q.velocity[i]).norm())
        .fold(0.0, f64::max);
    println!(
        "t = {} / {}, steps {} / {}; largest velocity difference {dv:.3e} m/s, pressure {dp:.3e} Pa",
        a.state.time, b.state.time, a.state.steps, b.state.steps
    );
    for &(d, i) in worst.iter().take(5) {
        println!(
            "particle {i} at ({:.4}, {:.4}): position difference {d:.3e} m, pressure {} / {}, free surface {} / {}",
            p.position[i].x, p.position[i].y, p.pressure[i], q.pressure[i], p.free_surface[i], q.free_surface[i]
        );
    }
}
