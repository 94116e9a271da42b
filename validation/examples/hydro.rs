//! Scratch driver for the hydrostatic case.
use validation::cases::hydrostatic::{run_variant, Setup, Variant};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dt: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(1e-3);
    let end: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(1.0);
    for v in [Variant::PnuMps, Variant::Refined] {
        let setup = Setup {
            particle_size: 0.01,
            dt,
            end_time: end,
            window: end / 3.0,
        };
        match run_variant(v, setup) {
            Ok(r) => {
                let mut m = r.metrics.clone();
                m.as_object_mut().unwrap().remove("model");
                println!("{:?}: {}", v, m)
            }
            Err(e) => println!("{:?}: ERROR {e}", v),
        }
    }
}
