//! Scenes built from the paper's geometry: particles and walls ready to run.

use mps_core::geometry::{fill_rectangle, fixed_particle_wall};
use mps_core::solver::State;
use mps_core::walls::MirrorWall;
use mps_core::{ParticleKind, Particles, Vec2};

/// Layers of a fixed-particle wall (wall layer plus dummies): `ceil(re_lap / l0) = 4` for
/// the Laplacian radius 3.1 l0 (METHOD.md section 5).
pub const WALL_LAYERS: usize = 4;

/// How a scene's walls are represented: the same geometry either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WallKind {
    /// Fixed wall particles and dummy layers on the lattice (PNU-MPS; Fig. 2a).
    FixedParticles,
    /// Moving-particle walls: mirror ghosts behind the wall polylines (Fig. 2b).
    Mirror,
}

/// A rectangular tank with still water: bed at `y = 0`, side walls at `x = 0` and
/// `x = width`, water filling `[0, width] x [0, depth]`, walls up to `wall_height`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tank {
    /// Inner width, metres.
    pub width: f64,
    /// Still-water depth, metres.
    pub depth: f64,
    /// Height of the side walls above the bed, metres.
    pub wall_height: f64,
    /// Particle size `l0`, metres.
    pub particle_size: f64,
}

impl Tank {
    /// The tank's walls as one polyline, fluid on the left: down the left wall, along the
    /// bed, up the right wall.
    pub fn wall_line(&self) -> Vec<Vec2> {
        vec![
            Vec2::new(0.0, self.wall_height),
            Vec2::new(0.0, 0.0),
            Vec2::new(self.width, 0.0),
            Vec2::new(self.width, self.wall_height),
        ]
    }

    /// Fluid on the lattice, then a fixed-particle wall (wall layer and dummies).
    /// Errors when the particle size does not fit the geometry.
    pub fn build(&self) -> Result<State, String> {
        self.build_with(WallKind::FixedParticles)
    }

    /// Fluid on the lattice and walls of the given kind.
    pub fn build_with(&self, walls: WallKind) -> Result<State, String> {
        let l0 = self.particle_size;
        for (name, v) in [
            ("width", self.width),
            ("depth", self.depth),
            ("wall_height", self.wall_height),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("tank {name} must be positive, got {v}"));
            }
        }
        if !(l0.is_finite() && l0 > 0.0) {
            return Err(format!("particle size must be positive, got {l0}"));
        }
        if self.width < 4.0 * l0 || self.depth < 4.0 * l0 {
            return Err(format!(
                "particle size {l0} m is too coarse for a {} m x {} m tank: need at least 4 particles \
                 across and deep",
                self.width, self.depth
            ));
        }
        let mut particles = Particles::new();
        particles.extend(
            ParticleKind::Fluid,
            fill_rectangle(Vec2::zeros(), Vec2::new(self.width, self.depth), l0),
        );
        let mut state = State::default();
        match walls {
            WallKind::FixedParticles => {
                let wall = fixed_particle_wall(&self.wall_line(), l0, WALL_LAYERS);
                particles.extend(ParticleKind::Wall, wall.wall);
                particles.extend(ParticleKind::Dummy, wall.dummy);
            }
            WallKind::Mirror => state.walls.push(MirrorWall::fixed(self.wall_line())),
        }
        state.particles = particles;
        Ok(state)
    }
}

/// Still water over a bed given as a polyline (fluid on the left), up to the still level
/// `depth`: a flat tank, a beach, or the composite bathymetry. Fluid particles fill the
/// lattice points below the still level and at least half a spacing inside the walls
/// (so a mirror ghost is never closer than one spacing to its source); walls are built
/// from the same polyline in either treatment.
#[derive(Clone, Debug, PartialEq)]
pub struct Basin {
    /// The walls as one polyline, fluid on the left (for a tank: down the left wall, along
    /// the bed, up the right wall or slope).
    pub walls: Vec<Vec2>,
    /// Still-water level above `y = 0`, metres.
    pub depth: f64,
    /// Particle size `l0`, metres.
    pub particle_size: f64,
}

impl Basin {
    /// Builds the basin with walls of the given kind.
    pub fn build(&self, walls: WallKind) -> Result<State, String> {
        let l0 = self.particle_size;
        if !(l0.is_finite() && l0 > 0.0) {
            return Err(format!("particle size must be positive, got {l0}"));
        }
        if self.walls.len() < 2 {
            return Err("a basin needs a wall polyline of at least 2 points".into());
        }
        let (mut lo, mut hi) = (Vec2::repeat(f64::INFINITY), Vec2::repeat(f64::NEG_INFINITY));
        for p in &self.walls {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let mut particles = Particles::new();
        let candidates = fill_rectangle(lo, Vec2::new(hi.x, self.depth), l0);
        particles.extend(
            ParticleKind::Fluid,
            candidates.into_iter().filter(|p| {
                matches!(mps_core::geometry::signed_distance(&self.walls, *p), Some(d) if d >= 0.5 * l0 - 1e-9 * l0)
            }),
        );
        if particles.is_empty() {
            return Err(format!(
                "no fluid particle fits below the still level {} m",
                self.depth
            ));
        }
        let mut state = State::default();
        match walls {
            WallKind::FixedParticles => {
                let wall = fixed_particle_wall(&self.walls, l0, WALL_LAYERS);
                particles.extend(ParticleKind::Wall, wall.wall);
                particles.extend(ParticleKind::Dummy, wall.dummy);
            }
            WallKind::Mirror => state.walls.push(MirrorWall::fixed(self.walls.clone())),
        }
        state.particles = particles;
        Ok(state)
    }
}

/// A flat wave tank with a piston wave maker: paddle at rest at `x = 0`, flat bed, a
/// vertical wall at `x = length`, still water `depth` deep, walls `wall_height` high. The
/// walls are one moving-particle polyline whose first segment is the paddle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaveTank {
    /// Distance from the paddle's rest position to the far wall, metres.
    pub length: f64,
    /// Still-water depth, metres.
    pub depth: f64,
    /// Height of paddle and wall, metres.
    pub wall_height: f64,
    /// Particle size `l0`, metres.
    pub particle_size: f64,
}

impl WaveTank {
    /// The tank at rest, with moving-particle walls.
    pub fn build(&self) -> Result<State, String> {
        let basin = Basin {
            walls: vec![
                Vec2::new(0.0, self.wall_height),
                Vec2::zeros(),
                Vec2::new(self.length, 0.0),
                Vec2::new(self.length, self.wall_height),
            ],
            depth: self.depth,
            particle_size: self.particle_size,
        };
        if self.wall_height <= self.depth {
            return Err(format!(
                "walls ({} m) must stand above the water ({} m)",
                self.wall_height, self.depth
            ));
        }
        basin.build(WallKind::Mirror)
    }

    /// The tank with fixed-particle walls: a bed of wall and dummy particles reaching
    /// `behind` metres behind the paddle's rest position (so that the moving paddle never
    /// uncovers it), the far wall, and a paddle block of 4 lattice columns (wall layer
    /// facing the water, dummies behind) standing on the bed. Returns the state and the
    /// indices of the paddle's particles, which [`WaveTank::place_paddle_particles`] moves.
    pub fn build_fixed(&self, behind: f64) -> Result<(State, Vec<usize>), String> {
        let l0 = self.particle_size;
        let mut state = Basin {
            walls: vec![
                Vec2::new(-behind, 0.0),
                Vec2::new(self.length, 0.0),
                Vec2::new(self.length, self.wall_height),
            ],
            depth: self.depth,
            particle_size: l0,
        }
        .build(WallKind::FixedParticles)?;
        // The basin fills every lattice point above its bed; keep the water in front of the paddle.
        let keep: Vec<usize> = (0..state.particles.len())
            .filter(|&i| {
                state.particles.kind[i] != ParticleKind::Fluid
                    || state.particles.position[i].x > 0.0
            })
            .collect();
        let mut kept = Particles::new();
        for &i in &keep {
            kept.push(state.particles.kind[i], state.particles.position[i]);
        }
        let mut paddle = Vec::new();
        let rows = (self.wall_height / l0).round() as i64;
        for column in 0..WALL_LAYERS as i64 {
            for row in 0..rows {
                let kind = if column == 0 {
                    ParticleKind::Wall
                } else {
                    ParticleKind::Dummy
                };
                paddle.push(kept.len());
                kept.push(
                    kind,
                    Vec2::new(-(column as f64 + 0.5) * l0, (row as f64 + 0.5) * l0),
                );
            }
        }
        state.particles = kept;
        Ok((state, paddle))
    }

    /// Moves the fixed-particle paddle: each particle at its rest position (given at
    /// build time, `rest`) shifted by the paddle's displacement, with its velocity.
    pub fn place_paddle_particles(
        state: &mut State,
        particles: &[usize],
        rest: &[Vec2],
        paddle: mps_core::wavemaker::PaddleState,
    ) {
        for (&i, r) in particles.iter().zip(rest) {
            state.particles.position[i] = Vec2::new(r.x + paddle.position, r.y);
            state.particles.velocity[i] = Vec2::new(paddle.velocity, 0.0);
        }
    }

    /// Moves the paddle (the first segment of wall 0) to `paddle`'s position, with its
    /// velocity and acceleration.
    pub fn place_paddle(state: &mut State, paddle: mps_core::wavemaker::PaddleState) {
        let wall = &mut state.walls[0];
        wall.polyline[0].x = paddle.position;
        wall.polyline[1].x = paddle.position;
        wall.velocity[0] = Vec2::new(paddle.velocity, 0.0);
        wall.acceleration[0] = Vec2::new(paddle.acceleration, 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_tank_has_1600_water_particles() {
        let s = Tank {
            width: 0.4,
            depth: 0.4,
            wall_height: 0.44,
            particle_size: 0.01,
        }
        .build()
        .unwrap();
        assert_eq!(s.particles.count(ParticleKind::Fluid), 1600);
        // Wall layer: 40 along the bed, 44 up each side, and the two corners.
        assert_eq!(s.particles.count(ParticleKind::Wall), 40 + 2 * 44 + 2);
    }

    #[test]
    fn too_coarse_particles_are_refused() {
        let err = Tank {
            width: 0.4,
            depth: 0.02,
            wall_height: 0.1,
            particle_size: 0.01,
        }
        .build()
        .unwrap_err();
        assert!(err.contains("too coarse"), "{err}");
    }
}
