//! The particle state: plain data, struct-of-arrays, public fields.

use crate::Vec2;

/// What a particle is. Kinds are fixed for a particle's life.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum ParticleKind {
    /// A fluid particle: moves, carries pressure, is an unknown of the pressure equation.
    Fluid,
    /// A fixed-wall particle (the wall layer of the PNU-MPS wall): follows the wall's
    /// prescribed motion and is an unknown of the pressure equation.
    Wall,
    /// A dummy particle behind the wall layer: counts in the number density only; its
    /// pressure is zero and it takes no part in the pressure equation or the gradient.
    Dummy,
    /// A mirror image of a fluid particle behind a moving-particle wall (the paper's
    /// Fig. 2b). Ghosts are made by the solver at every stage and never stored in a
    /// scene's state.
    Ghost,
}

impl ParticleKind {
    /// Whether the particle is part of a solid (wall or dummy).
    #[inline]
    pub fn is_solid(self) -> bool {
        matches!(self, ParticleKind::Wall | ParticleKind::Dummy)
    }

    /// Whether operators are evaluated at the particle (fluid and wall particles).
    #[inline]
    pub fn is_target(self) -> bool {
        matches!(self, ParticleKind::Fluid | ParticleKind::Wall)
    }

    /// Whether the particle carries a pressure that the gradient and the pressure
    /// Laplacian use (all but dummies).
    #[inline]
    pub fn has_pressure(self) -> bool {
        !matches!(self, ParticleKind::Dummy)
    }
}

/// All particles of a scene, one entry per particle in every vector.
///
/// Invariant: every vector has the same length, and particles are never reordered by
/// the solver, so an index names the same particle for the whole run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    /// Positions in metres.
    pub position: Vec<Vec2>,
    /// Velocities in metres per second.
    pub velocity: Vec<Vec2>,
    /// Pressure in pascals (relative to the atmosphere).
    pub pressure: Vec<f64>,
    /// Particle number density `n_i` (eq. 5) at the last pressure solve.
    pub number_density: Vec<f64>,
    /// Number of neighbours within the number-density radius at the last pressure solve.
    pub neighbour_count: Vec<u32>,
    /// Whether the particle was a free-surface (Dirichlet, p = 0) particle at the last
    /// pressure solve.
    pub free_surface: Vec<bool>,
    /// Eddy viscosity `nu_t` of the SPS closure at the start of the last step, m^2/s
    /// (zero where no turbulence model runs; not part of a checkpoint, as it is
    /// recomputed from the velocities at every step).
    pub eddy_viscosity: Vec<f64>,
    /// Sub-particle-scale turbulent kinetic energy `k` of the SPS closure at the start of
    /// the last step, m^2/s^2 (zero where no turbulence model runs).
    pub turbulent_energy: Vec<f64>,
    /// The kind of each particle.
    pub kind: Vec<ParticleKind>,
}

impl Particles {
    /// An empty set.
    pub fn new() -> Particles {
        Particles::default()
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Appends a particle at rest with zero pressure.
    pub fn push(&mut self, kind: ParticleKind, position: Vec2) {
        self.position.push(position);
        self.velocity.push(Vec2::zeros());
        self.pressure.push(0.0);
        self.number_density.push(0.0);
        self.neighbour_count.push(0);
        self.free_surface.push(false);
        self.eddy_viscosity.push(0.0);
        self.turbulent_energy.push(0.0);
        self.kind.push(kind);
    }

    /// Appends particles of one kind at the given positions.
    pub fn extend(&mut self, kind: ParticleKind, positions: impl IntoIterator<Item = Vec2>) {
        for p in positions {
            self.push(kind, p);
        }
    }

    /// Keeps the first `n` particles.
    pub fn truncate(&mut self, n: usize) {
        self.position.truncate(n);
        self.velocity.truncate(n);
        self.pressure.truncate(n);
        self.number_density.truncate(n);
        self.neighbour_count.truncate(n);
        self.free_surface.truncate(n);
        self.eddy_viscosity.truncate(n);
        self.turbulent_energy.truncate(n);
        self.kind.truncate(n);
    }

    /// Number of particles of a kind.
    pub fn count(&self, kind: ParticleKind) -> usize {
        self.kind.iter().filter(|&&k| k == kind).count()
    }

    /// Indices of the particles of a kind, in order.
    pub fn indices_of(&self, kind: ParticleKind) -> impl Iterator<Item = usize> + '_ {
        self.kind
            .iter()
            .enumerate()
            .filter(move |(_, &k)| k == kind)
            .map(|(i, _)| i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_keeps_vectors_aligned() {
        let mut p = Particles::new();
        p.push(ParticleKind::Fluid, Vec2::new(0.0, 1.0));
        p.extend(
            ParticleKind::Wall,
            [Vec2::new(1.0, 0.0), Vec2::new(2.0, 0.0)],
        );
        assert_eq!(p.len(), 3);
        assert_eq!(p.velocity.len(), 3);
        assert_eq!(p.kind.len(), 3);
        assert_eq!(p.count(ParticleKind::Wall), 2);
        assert_eq!(
            p.indices_of(ParticleKind::Wall).collect::<Vec<_>>(),
            vec![1, 2]
        );
        assert!(ParticleKind::Dummy.is_solid() && !ParticleKind::Fluid.is_solid());
    }
}
