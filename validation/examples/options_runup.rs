//! What the model options beyond the paper do to run-up: the vertical-wall or a slope tank's runs
//! with each option beside the preset's.
//!
//! `cargo run --release -p validation --example options_runup -- vertical 0.01 0.1,0.3,0.6`
//! (tank `vertical`, `slope45` or `slope26`; a particle size; target heights H/h).

use validation::cases::runup::{self, Member, ModelOptions, RunSpec};
use validation::cases::{map_concurrently, runup_slope, runup_vertical_wall};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: options_runup vertical|slope45|slope26 L0 EPS[,EPS...] [OPTION,...]";
    let [tank, l0, eps, rest @ ..] = &args[..] else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let tank = match tank.as_str() {
        "vertical" => runup_vertical_wall::TANK,
        "slope45" => runup_slope::SLOPES[0].tank,
        "slope26" => runup_slope::SLOPES[1].tank,
        other => {
            eprintln!("unknown tank {other}; {usage}");
            std::process::exit(2);
        }
    };
    let l0: f64 = l0.parse().expect("L0 is a number");
    let heights: Vec<f64> = eps
        .split(',')
        .map(|e| e.parse().expect("EPS are numbers"))
        .collect();
    let members: Vec<Member> = match rest.first() {
        None => vec![
            Member::Default,
            Member::Options(ModelOptions::SurfaceDistance),
            Member::Options(ModelOptions::RelaxedDensity),
            Member::Options(ModelOptions::Both),
        ],
        Some(list) => list
            .split(',')
            .map(|m| match m {
                "default" => Member::Default,
                "surface_distance" => Member::Options(ModelOptions::SurfaceDistance),
                "relaxed_density" => Member::Options(ModelOptions::RelaxedDensity),
                "both" => Member::Options(ModelOptions::Both),
                "sps" => Member::Sps,
                other => panic!("unknown option {other}"),
            })
            .collect(),
    };
    let specs: Vec<RunSpec> = heights
        .iter()
        .flat_map(|&e| {
            members
                .iter()
                .map(move |&m| RunSpec::mirror(e, l0).as_member(m))
        })
        .collect();
    let results = map_concurrently(&specs, |s, threads| {
        runup::run_one(&tank, s, &validation::checkpoints::Slot::threads(threads))
    });
    println!("eps\tl0\tmember\tgenerated H/h\tR/h tip\tR/h film\twall s\tCG its");
    for (s, r) in specs.iter().zip(results) {
        match r {
            Ok(r) => println!(
                "{}\t{}\t{}\t{:.4}\t{:.4}\t{:.4}\t{:.1}\t{:.2}",
                s.eps,
                s.l0,
                s.member.key(),
                r.generated,
                r.runup,
                r.runup_film,
                r.stats.wall_time_s,
                r.stats.mean_ppe_iterations
            ),
            Err(e) => println!("{}\t{}\t{}\tFAILED: {e}", s.eps, s.l0, s.member.key()),
        }
    }
}
