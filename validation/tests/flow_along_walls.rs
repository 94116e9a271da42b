//! Flow along a bed in both wall treatments: a dam break, whose surge front
//! runs along the bed, must travel as far over mirror walls as over fixed-particle walls.
//! With the no-slip mirror ghosts reversing the tangential velocity in every operator
//! (`NoSlipScope::AllOperators`), their image of an accelerating flow along the bed, not
//! divergence-free, read as a compression in the pressure source: the front ran about 26%
//! farther than over fixed walls (and than two SPH codes) at t = 0.41 s in a 1 m x 2 m
//! column. Now only the viscous term sees the no-slip image (`NoSlipScope::Viscous`).

use mps_core::{ParticleKind, Particles};
use mps_scene::format::{NoSlipScopeSpec, WallTreatment};
use mps_scene::Scene;
use validation::runner::run;

/// A 0.5 m wide, 1 m high water column at the left of a 2 m tank, l0 = 0.02 m (1250
/// particles), adaptive step (Courant 0.2, at most 1 ms), 0.3 s.
const DAM_BREAK: &str = r#"
name = "dam_break"
[particles]
size = 0.02
[time]
end = 0.3
courant = 0.2
max_dt = 1.0e-3
[[wall]]
points = [[0.0, 1.5], [0.0, 0.0], [2.0, 0.0], [2.0, 1.5]]
[[fluid]]
kind = "rectangle"
min = [0.0, 0.0]
max = [0.5, 1.0]
"#;

/// The surge front: the farthest fluid particle within 0.1 m of the bed.
fn front(p: &Particles) -> f64 {
    p.indices_of(ParticleKind::Fluid)
        .filter(|&i| p.position[i].y < 0.1)
        .map(|i| p.position[i].x)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn front_after_dam_break(walls: WallTreatment, no_slip: bool, scope: NoSlipScopeSpec) -> f64 {
    let mut scene = Scene::from_toml(DAM_BREAK).unwrap();
    scene.model.walls = walls;
    scene.model.no_slip = no_slip;
    scene.model.no_slip_scope = scope;
    let sim = scene.build().unwrap();
    let mut state = sim.state.clone();
    let mut solver = sim.solver().unwrap();
    run(&mut solver, &mut state, sim.end_time, |_, _| {}).unwrap();
    front(&state.particles)
}

#[test]
fn a_dam_break_front_travels_as_far_over_mirror_walls_as_over_fixed_walls() {
    let column = 0.5;
    let fixed = front_after_dam_break(
        WallTreatment::FixedParticles,
        true,
        NoSlipScopeSpec::Viscous,
    );
    let no_slip = front_after_dam_break(WallTreatment::Mirror, true, NoSlipScopeSpec::Viscous);
    let free_slip = front_after_dam_break(WallTreatment::Mirror, false, NoSlipScopeSpec::Viscous);
    let everywhere =
        front_after_dam_break(WallTreatment::Mirror, true, NoSlipScopeSpec::AllOperators);
    eprintln!(
        "front at 0.3 s: fixed {fixed:.4} m, mirror no-slip {no_slip:.4}, free slip \
         {free_slip:.4}, no-slip in every operator {everywhere:.4}"
    );
    let travelled = fixed - column;
    assert!(travelled > 0.5, "the surge barely moved: {travelled} m");
    // Within 5% of the distance travelled: the two treatments place the wall half a
    // spacing apart at the column's foot, which alone is 1% of it.
    for (name, x) in [("no-slip", no_slip), ("free-slip", free_slip)] {
        assert!(
            (x - fixed).abs() < 0.05 * travelled,
            "{name} mirror front {x:.4} m against fixed walls' {fixed:.4} m"
        );
    }
    // The mechanism: with the no-slip image in the divergence the front leaves the band.
    assert!(
        everywhere - fixed > 0.05 * travelled,
        "no-slip in every operator: {everywhere:.4} m against {fixed:.4} m"
    );
}
