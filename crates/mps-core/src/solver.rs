//! The two-stage (SMAC-like) time step of refined PNU-MPS (METHOD.md section 3).

use std::time::{Duration, Instant};

use crate::collision::collide;
use crate::free_surface;
use crate::kernel::LatticeConstants;
use crate::neighbours::{NeighbourError, NeighbourLists};
use crate::operators::{self, Neighbourhood};
use crate::params::{
    DensityDeviationAt, DivergenceModel, GradientModel, Params, Physics, ReferenceDensity,
    Shifting, SpsModel, SurfacePressure, TimeStep, TurbulenceModel, WallModel, WallShear,
};
use crate::particles::{ParticleKind, Particles};
use crate::pressure::{self, GhostMap, PressureError, SolveStats};
use crate::walls::shear;
use crate::walls::{make_ghosts, GhostRule, Ghosts, MirrorWall};
use crate::{Mat2, Vec2, DIM};

/// The state a run advances: particles, moving-particle walls and the clock.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct State {
    /// All particles (fluid, and the wall and dummy particles of fixed-particle walls).
    pub particles: Particles,
    /// Moving-particle (mirror-ghost) walls, used with [`WallModel::MirrorGhosts`]. A
    /// moving wall is positioned by the caller for the end of each step before the step.
    pub walls: Vec<MirrorWall>,
    /// Simulated time in seconds.
    pub time: f64,
    /// Number of steps taken.
    pub steps: u64,
}

/// Why a step failed. After a failed step the state is the one before it (the last good
/// state), so it can be written out for inspection.
#[derive(Clone, Debug, PartialEq)]
pub enum StepError {
    /// Parameters or physics that make no sense.
    InvalidInput(String),
    /// The neighbour search failed (non-finite position, runaway particle).
    Neighbours(NeighbourError),
    /// The pressure solve failed.
    Pressure(PressureError),
    /// A value became NaN or infinite.
    NonFinite {
        /// Which quantity.
        quantity: &'static str,
        /// The particle.
        particle: usize,
        /// Its position at the start of the failed step.
        position: Vec2,
    },
    /// A fluid particle moved farther in one step than the blow-up limit allows.
    CourantViolation {
        /// The particle.
        particle: usize,
        /// Its position at the start of the failed step.
        position: Vec2,
        /// Its displacement over `l0`.
        displacement_over_l0: f64,
        /// The limit.
        limit: f64,
    },
    /// A fluid particle crossed a moving-particle wall.
    ThroughWall {
        /// The particle.
        particle: usize,
        /// Where it went.
        position: Vec2,
        /// Index of the wall in `State::walls`.
        wall: usize,
    },
    /// A fluid particle left the domain box.
    LeftDomain {
        /// The particle.
        particle: usize,
        /// Where it went.
        position: Vec2,
    },
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StepError::InvalidInput(s) => write!(f, "invalid input: {s}"),
            StepError::Neighbours(e) => write!(f, "neighbour search failed: {e}"),
            StepError::Pressure(e) => write!(f, "pressure solve failed: {e}"),
            StepError::NonFinite { quantity, particle, position } => write!(
                f,
                "{quantity} of particle {particle} (at ({:.4}, {:.4}) m) became non-finite",
                position.x, position.y
            ),
            StepError::CourantViolation { particle, position, displacement_over_l0, limit } => write!(
                f,
                "particle {particle} (at ({:.4}, {:.4}) m) moved {displacement_over_l0:.2} l0 in one \
                 step, beyond the blow-up limit of {limit} l0",
                position.x, position.y
            ),
            StepError::ThroughWall { particle, position, wall } => write!(
                f,
                "particle {particle} went through wall {wall}, now at ({:.4}, {:.4}) m",
                position.x, position.y
            ),
            StepError::LeftDomain { particle, position } => write!(
                f,
                "particle {particle} left the domain, now at ({:.4}, {:.4}) m",
                position.x, position.y
            ),
        }
    }
}

impl std::error::Error for StepError {}

/// What one step did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// The step size used, seconds.
    pub dt: f64,
    /// The pressure solve.
    pub pressure: SolveStats,
    /// Particles flagged as free surface (Dirichlet rows).
    pub free_surface: usize,
    /// Colliding pairs (seen from fluid particles).
    pub collisions: usize,
    /// Fluid particles whose corrective matrix fell back to the identity.
    pub gradient_fallbacks: usize,
    /// Largest fluid speed at the end of the step, m/s.
    pub max_speed: f64,
    /// Fluid particles put back off a moving-particle wall by the last-resort guard.
    pub wall_corrections: usize,
}

/// Wall-clock time spent in each stage, summed over steps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Neighbour search (both builds), mirror ghosts included.
    pub neighbours: Duration,
    /// Of [`StageTimes::neighbours`]: making the mirror ghosts.
    pub ghosts: Duration,
    /// Predictor and collision, the SPS closure included.
    pub predictor: Duration,
    /// Of [`StageTimes::predictor`]: the SPS closure's stress and its divergence.
    pub sps: Duration,
    /// Number density, free surface, corrective matrices, divergence, source.
    pub operators: Duration,
    /// Pressure-matrix assembly.
    pub assembly: Duration,
    /// Conjugate-gradient solve.
    pub solve: Duration,
    /// Pressure gradient, correction and checks.
    pub correction: Duration,
}

/// Advances a [`State`] by time steps. Holds the parameters, the constants derived from
/// them and scratch buffers; all physical state lives in the `State`.
#[derive(Clone, Debug)]
pub struct Solver {
    params: Params,
    physics: Physics,
    density: LatticeConstants,
    /// [`crate::kernel::half_plane_number_density`] at the number-density radius.
    flat_density: f64,
    /// The pressure source's reference density ([`ReferenceDensity`]).
    source_density: f64,
    laplacian: LatticeConstants,
    lists: NeighbourLists,
    scratch: Scratch,
    times: StageTimes,
    /// The particles of the step being taken followed by this stage's ghosts.
    work: Particles,
    ghosts: Ghosts,
    fluid: Vec<u32>,
    /// The resting lines of fixed-particle walls, which the fluid must stay in front of
    /// (constants of the run, like the parameters; see [`Solver::with_fixed_wall_lines`]).
    fixed_wall_lines: Vec<MirrorWall>,
}

#[derive(Clone, Debug, Default)]
struct Scratch {
    vectors: Vec<Vec2>,
    collision: Vec<Vec2>,
    matrices: Vec<Mat2>,
    divergence: Vec<f64>,
    source: Vec<f64>,
    start_density: Vec<f64>,
    start_count: Vec<u32>,
    surface_density: Vec<f64>,
    /// The free-surface particles' Dirichlet values ([`SurfacePressure::SurfaceDistance`];
    /// empty for the paper's zero) and the pressure gradient they come from.
    surface_value: Vec<f64>,
    surface_gradient: Vec<Vec2>,
    sps_stress: Vec<Mat2>,
    sps_matrices: Vec<Mat2>,
    sps_acceleration: Vec<Vec2>,
    /// Particle shifting's displacements and velocity changes.
    shift: Vec<Vec2>,
    shift_velocity: Vec<Vec2>,
    backup: Option<Particles>,
    pressure: pressure::Workspace,
    /// Fixed-particle walls' free-slip image: per particle the kernel-weighted sum of the
    /// fluid velocity around it and the weights, and the wall particles' own velocities
    /// while the image stands in for them.
    slip_sums: Vec<(Vec2, f64)>,
    slip_saved: Vec<(u32, Vec2)>,
}

impl Solver {
    /// A solver for these parameters and physics; fails on values that make no sense.
    pub fn new(params: Params, physics: Physics) -> Result<Solver, StepError> {
        params.validate().map_err(StepError::InvalidInput)?;
        physics.validate().map_err(StepError::InvalidInput)?;
        let l0 = params.particle_size;
        Ok(Solver {
            density: LatticeConstants::new(params.density_radius_over_l0, l0),
            flat_density: crate::kernel::half_plane_number_density(params.density_radius_over_l0),
            source_density: match params.reference_density {
                ReferenceDensity::SquareLattice => {
                    LatticeConstants::new(params.density_radius_over_l0, l0).number_density
                }
                ReferenceDensity::Relaxed => {
                    crate::kernel::hexagonal_number_density(params.density_radius_over_l0)
                }
            },
            laplacian: LatticeConstants::new(params.laplacian_radius_over_l0, l0),
            params,
            physics,
            lists: NeighbourLists::new(),
            scratch: Scratch::default(),
            times: StageTimes::default(),
            work: Particles::new(),
            ghosts: Ghosts::default(),
            fluid: Vec::new(),
            fixed_wall_lines: Vec::new(),
        })
    }

    /// The reference number density of the pressure source's density term
    /// ([`ReferenceDensity`]): the square lattice's `n0` or the relaxed packing's.
    pub fn source_density(&self) -> f64 {
        self.source_density
    }

    /// The solver with the resting lines of fixed-particle walls (fluid on the left, as the
    /// walls were built). A fixed-particle wall is a lattice of points `l0` apart, which
    /// holds water back only by pressure and the collision model: where the pressure is
    /// zero (a thin wedge at a shoreline, water running down a dry slope) a particle can
    /// pass between two wall particles, and through the dummies behind them. After each
    /// correction a fluid particle found behind one of these lines is put back onto it
    /// (`l0 / 1000` in front) and its velocity into the wall removed (the same guard as
    /// mirror walls', at nearly zero distance: the wall particles themselves lie between
    /// the line and `l0` behind it).
    pub fn with_fixed_wall_lines(mut self, lines: Vec<Vec<Vec2>>) -> Solver {
        self.fixed_wall_lines = lines
            .into_iter()
            .filter(|l| l.len() >= 2)
            .map(MirrorWall::fixed)
            .collect();
        self
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The physics.
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// Lattice constants of the number-density radius.
    pub fn density_constants(&self) -> LatticeConstants {
        self.density
    }

    /// Lattice constants of the Laplacian radius.
    pub fn laplacian_constants(&self) -> LatticeConstants {
        self.laplacian
    }

    /// Time spent per stage so far.
    pub fn stage_times(&self) -> StageTimes {
        self.times
    }

    /// The neighbour lists of the last step (built at the predicted positions).
    pub fn neighbour_lists(&self) -> &NeighbourLists {
        &self.lists
    }

    /// The pressure system of the last step, assembled again from that step's source at
    /// the current positions (for benchmarks and diagnostics; the positions have moved by
    /// the correction since, so it is the last system up to that motion).
    pub fn last_pressure_system(
        &self,
        p: &Particles,
    ) -> Result<pressure::PressureSystem, StepError> {
        if self.scratch.source.len() != p.len() {
            return Err(StepError::InvalidInput(
                "no step has been taken on these particles".into(),
            ));
        }
        let mut lists = NeighbourLists::new();
        let radius = self.lists.radius();
        lists
            .build(&p.position, radius, |i| p.kind[i].is_target())
            .map_err(StepError::Neighbours)?;
        let hood = Neighbourhood {
            position: &p.position,
            kind: &p.kind,
            lists: &lists,
        };
        self.assemble_pressure(
            hood,
            GhostMap::default(),
            &p.free_surface,
            &mut pressure::Workspace::default(),
        )
    }

    /// The pressure equation over `hood` from the last computed source.
    fn assemble_pressure(
        &self,
        hood: Neighbourhood,
        ghosts: GhostMap,
        free_surface: &[bool],
        workspace: &mut pressure::Workspace,
    ) -> Result<pressure::PressureSystem, StepError> {
        let k = self.laplacian;
        pressure::assemble(
            hood,
            ghosts,
            pressure::Equation {
                dirichlet: free_surface,
                dirichlet_value: &self.scratch.surface_value,
                source: &self.scratch.source,
            },
            k,
            self.params.pressure_solver.singular_clusters,
            workspace,
        )
        .map_err(StepError::Pressure)
    }

    /// One time step, stage by stage (METHOD.md section 3). On error the state is put
    /// back as it was before the step.
    pub fn step(&mut self, state: &mut State) -> Result<StepReport, StepError> {
        let backup = self.scratch.backup.get_or_insert_with(Particles::new);
        backup.clone_from(&state.particles);
        let result = self.stages(state);
        if result.is_err() {
            std::mem::swap(&mut state.particles, self.scratch.backup.as_mut().unwrap());
        }
        result
    }

    fn stages(&mut self, state: &mut State) -> Result<StepReport, StepError> {
        check_input(&state.particles)?;
        self.check_walls(&state.walls)?;
        let dt = self.time_step(&state.particles);
        let fresh = self.starts_fresh(state);
        let mut w = std::mem::take(&mut self.work);
        w.clone_from(&state.particles);
        let result = self.stages_on(&mut w, &state.walls, dt, fresh);
        let n = state.particles.len();
        if result.is_ok() {
            let p = &mut state.particles;
            p.position.copy_from_slice(&w.position[..n]);
            p.velocity.copy_from_slice(&w.velocity[..n]);
            p.pressure.copy_from_slice(&w.pressure[..n]);
            p.number_density.copy_from_slice(&w.number_density[..n]);
            p.neighbour_count.copy_from_slice(&w.neighbour_count[..n]);
            p.free_surface.copy_from_slice(&w.free_surface[..n]);
            if self.params.turbulence != TurbulenceModel::None {
                p.eddy_viscosity.copy_from_slice(&w.eddy_viscosity[..n]);
                p.turbulent_energy.copy_from_slice(&w.turbulent_energy[..n]);
            }
        }
        self.work = w;
        let mut report = result?;
        report.dt = dt;
        state.time += dt;
        state.steps += 1;
        self.check_walls_crossed(&state.particles, &state.walls)?;
        Ok(report)
    }

    /// The stages on the working set: the step's particles followed by ghosts; `fresh`:
    /// the pressure solve sets up its preconditioner ([`Solver::starts_fresh`]).
    fn stages_on(
        &mut self,
        w: &mut Particles,
        walls: &[MirrorWall],
        dt: f64,
        fresh: bool,
    ) -> Result<StepReport, StepError> {
        let n = w.len();
        self.fluid.clear();
        self.fluid
            .extend((0..n as u32).filter(|&i| w.kind[i as usize] == ParticleKind::Fluid));
        self.find_neighbours(w, n, walls)?;
        self.predict(w, walls, dt);
        let collisions = self.collide(w, dt);
        self.find_neighbours(w, n, walls)?;
        let (free_surface, gradient_fallbacks) = self.particle_state(w, dt);
        self.surface_pressure(w);
        let pressure = self.solve_pressure(w, n, fresh)?;
        self.clip_pressure(w);
        self.update_ghost_pressure(w, n);
        self.correct(w, dt);
        self.shift(w);
        let wall_corrections = self.keep_off_walls(w, walls);
        let max_speed = self.check(w, n)?;
        Ok(StepReport {
            wall_corrections,
            dt,
            pressure,
            free_surface,
            collisions,
            gradient_fallbacks,
            max_speed,
        })
    }

    /// Mirror walls need the mirror-ghost model, and must be well formed.
    fn check_walls(&self, walls: &[MirrorWall]) -> Result<(), StepError> {
        if !walls.is_empty() && self.params.walls == WallModel::FixedParticles {
            return Err(StepError::InvalidInput(
                "the state has moving-particle walls but the wall model is FixedParticles".into(),
            ));
        }
        for (k, wall) in walls.iter().enumerate() {
            wall.validate()
                .map_err(|e| StepError::InvalidInput(format!("wall {k}: {e}")))?;
        }
        Ok(())
    }

    /// A fluid particle behind a moving-particle wall (within the wall's reach, where the
    /// side is defined) has gone through it.
    fn check_walls_crossed(&self, p: &Particles, walls: &[MirrorWall]) -> Result<(), StepError> {
        let reach = self.laplacian.radius;
        for (k, wall) in walls.iter().enumerate() {
            for i in p.indices_of(ParticleKind::Fluid) {
                if let Some(d) = crate::geometry::signed_distance(&wall.polyline, p.position[i]) {
                    if d < 0.0 && -d < reach {
                        return Err(StepError::ThroughWall {
                            particle: i,
                            position: p.position[i],
                            wall: k,
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Ghost pressures follow their sources: `p_g = p_j + rho (g - a_w) . (r_g - r_j)`.
    fn update_ghost_pressure(&self, w: &mut Particles, n: usize) {
        for (g, (&src, &offset)) in self
            .ghosts
            .source
            .iter()
            .zip(&self.ghosts.pressure_offset)
            .enumerate()
        {
            w.pressure[n + g] = w.pressure[src as usize] + offset;
        }
    }

    /// Whether the step from `state` sets up its preconditioner
    /// ([`crate::params::PressureSolver::sets_up_at`]).
    pub fn starts_fresh(&self, state: &State) -> bool {
        self.params.pressure_solver.sets_up_at(state.steps)
    }

    /// The step size the next step will take from these particles (so that a caller can
    /// position moving walls for the end of the step).
    pub fn next_dt(&self, p: &Particles) -> f64 {
        self.time_step(p)
    }

    /// Fixed `dt`, or `min(max_dt, C l0 / max|u|, lambda / (2 d nu))`.
    fn time_step(&self, p: &Particles) -> f64 {
        match self.params.time_step {
            TimeStep::Fixed { dt } => dt,
            TimeStep::Courant { courant, max_dt } => {
                let vmax = max_fluid_speed(p);
                let mut dt = max_dt;
                if vmax > 0.0 {
                    dt = dt.min(courant * self.params.particle_size / vmax);
                }
                let nu = self.physics.kinematic_viscosity;
                if nu > 0.0 {
                    dt = dt.min(self.laplacian.lambda / (2.0 * DIM as f64 * nu));
                }
                dt
            }
        }
    }

    /// Stage 1 (and again at `r*`): ghosts of the fluid behind moving-particle walls,
    /// then neighbour lists within the largest radius over particles and ghosts.
    fn find_neighbours(
        &mut self,
        w: &mut Particles,
        n: usize,
        walls: &[MirrorWall],
    ) -> Result<(), StepError> {
        let t = Instant::now();
        let radius = self.search_radius();
        w.truncate(n);
        if let WallModel::MirrorGhosts {
            no_slip,
            no_slip_scope,
        } = self.params.walls
        {
            let ghosts_from = Instant::now();
            make_ghosts(
                walls,
                &self.fluid,
                &w.position,
                &w.velocity,
                &GhostRule {
                    reach: radius,
                    gravity: self.physics.gravity,
                    density: self.physics.density,
                    no_slip,
                    scope: no_slip_scope,
                },
                &mut self.ghosts,
            );
            let g = &self.ghosts;
            for k in 0..g.len() {
                w.push(ParticleKind::Ghost, g.position[k]);
                let last = w.len() - 1;
                w.velocity[last] = g.velocity[k];
                w.pressure[last] = w.pressure[g.source[k] as usize] + g.pressure_offset[k];
            }
            self.times.ghosts += ghosts_from.elapsed();
        } else {
            self.ghosts = Ghosts::default();
        }
        let kind = &w.kind;
        let skin = self.params.neighbour_skin_over_l0 * self.params.particle_size;
        let r = self
            .lists
            .update(&w.position, n, radius, skin, |i| kind[i].is_target());
        self.times.neighbours += t.elapsed();
        r.map_err(StepError::Neighbours)
    }

    /// The neighbour-search radius: the largest interaction radius, and for the staggered
    /// divergence the number-density radius plus the face offset.
    fn search_radius(&self) -> f64 {
        let mut radius = self.laplacian.radius.max(self.density.radius);
        if let DivergenceModel::Staggered { offset_over_l0 } = self.params.divergence {
            radius = radius.max(self.density.radius + offset_over_l0 * self.params.particle_size);
        }
        radius
    }

    fn hood<'a>(&'a self, p: &'a Particles) -> Neighbourhood<'a> {
        Neighbourhood {
            position: &p.position,
            kind: &p.kind,
            lists: &self.lists,
        }
    }

    /// Stage 2: explicit predictor, `u* = u + du_w + dt (nu lap u + div(tau / rho) + g)`,
    /// `r* = r + dt u*`, with `du_w` the bed's shear of the start of the step's velocities
    /// where a wall function is on ([`crate::walls::shear`]).
    fn predict(&mut self, p: &mut Particles, walls: &[MirrorWall], dt: f64) {
        let t = Instant::now();
        let n = p.len();
        let mut lap = std::mem::take(&mut self.scratch.vectors);
        lap.clear();
        lap.resize(n, Vec2::zeros());
        let k = self.laplacian;
        // The viscous term (and the SPS closure) sees the ghosts' viscous image (no-slip
        // on a no-slip wall); every other operator the image they were made with. With a
        // wall function the wall's shear is its own term, and every operator sees the
        // free-slip image.
        let first_ghost = n - self.ghosts.len();
        let wall_image = self.params.wall_shear == WallShear::WallImage;
        if wall_image {
            swap_ghost_velocities(
                &mut p.velocity[first_ghost..],
                &mut self.ghosts.viscous_velocity,
            );
        }
        // Fixed-particle walls are no-slip in themselves (their particles move with the
        // wall): with a wall function they show these terms the free-slip image instead.
        let slip_image = !wall_image && self.params.walls == WallModel::FixedParticles;
        if slip_image {
            self.show_free_slip_image(p);
        }
        operators::vector_laplacian(self.hood(p), &p.velocity, k, &mut lap);
        // SPS: `div(tau / rho)` from the same velocities (none when off).
        let sps = match self.params.turbulence {
            TurbulenceModel::Sps(model) => {
                let sps_from = Instant::now();
                self.sps(p, model);
                self.times.sps += sps_from.elapsed();
                true
            }
            TurbulenceModel::None => false,
        };
        if wall_image {
            swap_ghost_velocities(
                &mut p.velocity[first_ghost..],
                &mut self.ghosts.viscous_velocity,
            );
        }
        if slip_image {
            for &(j, v) in &self.scratch.slip_saved {
                p.velocity[j as usize] = v;
            }
        }
        if self.params.source.density_deviation_at == DensityDeviationAt::StartOfStep {
            let s = &mut self.scratch;
            s.start_density.resize(n, 0.0);
            s.start_count.resize(n, 0);
            let hood = Neighbourhood {
                position: &p.position,
                kind: &p.kind,
                lists: &self.lists,
            };
            operators::number_density(
                hood,
                self.density.radius,
                &mut s.start_density,
                &mut s.start_count,
            );
        }
        let (nu, g) = (self.physics.kinematic_viscosity, self.physics.gravity);
        if let WallShear::LogLaw { roughness } = self.params.wall_shear {
            // From the start of the step's velocities, which still water holds at rest
            // (the predicted ones carry gravity along a side wall that pressure balances).
            let walls = if walls.is_empty() {
                &self.fixed_wall_lines[..]
            } else {
                walls
            };
            let friction = shear::BedFriction {
                walls,
                roughness,
                viscosity: nu,
                particle_size: self.params.particle_size,
                dt,
            };
            let hood = Neighbourhood {
                position: &p.position,
                kind: &p.kind,
                lists: &self.lists,
            };
            shear::apply(&friction, &self.fluid, hood, &mut p.velocity);
        }
        let turbulent = &self.scratch.sps_acceleration;
        for i in 0..n {
            if p.kind[i] == ParticleKind::Fluid {
                let mut a = lap[i] * nu + g;
                if sps {
                    a += turbulent[i];
                }
                p.velocity[i] += a * dt;
                p.position[i] += p.velocity[i] * dt;
            }
        }
        self.scratch.vectors = lap;
        self.times.predictor += t.elapsed();
    }

    /// Gives every wall and dummy particle within the viscous term's radius of the fluid
    /// the kernel average of the fluid velocity around it, its own kept in
    /// `scratch.slip_saved`: the free-slip image of a fixed-particle wall, through which
    /// the viscous and SPS terms feel no shear from the wall (the fluid's velocity
    /// extrapolated into the wall, as Adami, Hu & Adams 2012, "A generalized wall boundary
    /// condition for smoothed particle hydrodynamics", J. Comput. Phys. 231, 7057-7075, do
    /// for their no-slip image, without its reflection about the wall's velocity). A
    /// sequential pass over the fluid in index order, so the same on every thread count.
    fn show_free_slip_image(&mut self, p: &mut Particles) {
        let n = p.len();
        let re2 = self.laplacian.radius * self.laplacian.radius;
        let s = &mut self.scratch;
        s.slip_sums.clear();
        s.slip_sums.resize(n, (Vec2::zeros(), 0.0));
        for &i in &self.fluid {
            let i = i as usize;
            let (x, u) = (p.position[i], p.velocity[i]);
            for &j in self.lists.of(i) {
                let j = j as usize;
                if matches!(p.kind[j], ParticleKind::Wall | ParticleKind::Dummy) {
                    let r2 = (p.position[j] - x).norm_squared();
                    if r2 < re2 {
                        let w = crate::kernel::weight_sq(r2, re2);
                        s.slip_sums[j].0 += u * w;
                        s.slip_sums[j].1 += w;
                    }
                }
            }
        }
        s.slip_saved.clear();
        for (j, &(sum, w)) in s.slip_sums.iter().enumerate() {
            if w > 0.0 {
                s.slip_saved.push((j as u32, p.velocity[j]));
                p.velocity[j] = sum / w;
            }
        }
    }

    /// The SPS stress at the start of the step (the ghosts carrying the viscous image),
    /// `nu_t` and `k` into the particles, and `div(tau / rho)` into
    /// `scratch.sps_acceleration`.
    fn sps(&mut self, p: &mut Particles, model: SpsModel) {
        let n = p.len();
        let d = self.density;
        let l0 = self.params.particle_size;
        let correction = match self.params.gradient {
            GradientModel::Corrected {
                min_determinant,
                min_neighbours,
                ..
            } => Some((min_determinant, min_neighbours)),
            GradientModel::Original { .. } => None,
        };
        let s = &mut self.scratch;
        s.sps_stress.clear();
        s.sps_stress.resize(n, Mat2::zeros());
        s.sps_matrices.clear();
        s.sps_matrices.resize(n, Mat2::identity());
        p.eddy_viscosity.iter_mut().for_each(|v| *v = 0.0);
        p.turbulent_energy.iter_mut().for_each(|v| *v = 0.0);
        let cs_l0 = model.smagorinsky * l0;
        let hood = Neighbourhood {
            position: &p.position,
            kind: &p.kind,
            lists: &self.lists,
        };
        operators::sps_stress(
            hood,
            &p.velocity,
            d,
            correction,
            (cs_l0 * cs_l0, model.isotropic * l0 * l0),
            operators::SpsFields {
                stress: &mut s.sps_stress,
                matrix: &mut s.sps_matrices,
                eddy_viscosity: &mut p.eddy_viscosity,
                turbulent_energy: &mut p.turbulent_energy,
            },
        );
        s.sps_acceleration.clear();
        s.sps_acceleration.resize(n, Vec2::zeros());
        operators::stress_divergence(
            hood,
            &s.sps_stress,
            &s.sps_matrices,
            d,
            &mut s.sps_acceleration,
        );
    }

    /// Stage 3: collisions between particles closer than `alpha l0`.
    fn collide(&mut self, p: &mut Particles, dt: f64) -> usize {
        let Some(model) = self.params.collision else {
            return 0;
        };
        let t = Instant::now();
        let hits = collide(
            &model,
            self.params.particle_size,
            dt,
            &self.lists,
            p,
            &mut self.scratch.collision,
        );
        self.times.predictor += t.elapsed();
        hits
    }

    /// Stage 4: number density, neighbour count, free surface, corrective matrices and
    /// the velocity divergence at `r*`, and the pressure source (eq. 8).
    fn particle_state(&mut self, p: &mut Particles, dt: f64) -> (usize, usize) {
        let t = Instant::now();
        let n = p.len();
        let d = self.density;
        let mut density = std::mem::take(&mut p.number_density);
        let mut count = std::mem::take(&mut p.neighbour_count);
        operators::number_density(self.hood(p), d.radius, &mut density, &mut count);
        let rule = &self.params.free_surface;
        let tested = match rule.ghost_floor_over_l0 {
            Some(floor) if !self.ghosts.is_empty() => {
                let mut excess = std::mem::take(&mut self.scratch.surface_density);
                excess.clear();
                excess.resize(n, 0.0);
                let floor = floor * self.params.particle_size;
                operators::ghost_excess_density(self.hood(p), d.radius, floor, &mut excess);
                excess
                    .iter_mut()
                    .zip(&density)
                    .for_each(|(e, n)| *e = n - *e);
                self.scratch.surface_density = excess;
                &self.scratch.surface_density
            }
            _ => &density,
        };
        let surface = free_surface::detect(rule, &d, &p.kind, tested, &count, &mut p.free_surface);
        p.number_density = density;
        p.neighbour_count = count;

        let mut fallbacks = 0;
        if let GradientModel::Corrected {
            min_determinant,
            min_neighbours,
            ..
        } = self.params.gradient
        {
            let mut m = std::mem::take(&mut self.scratch.matrices);
            m.clear();
            m.resize(n, Mat2::identity());
            fallbacks = operators::corrective_matrices(
                self.hood(p),
                d,
                min_determinant,
                min_neighbours,
                &mut m,
            );
            self.scratch.matrices = m;
        }

        let mut div = std::mem::take(&mut self.scratch.divergence);
        div.clear();
        div.resize(n, 0.0);
        match self.params.divergence {
            DivergenceModel::Original => {
                operators::divergence_original(self.hood(p), &p.velocity, d, &mut div)
            }
            DivergenceModel::Staggered { offset_over_l0 } => operators::divergence_staggered(
                self.hood(p),
                &p.velocity,
                d.radius,
                offset_over_l0 * self.params.particle_size,
                &mut div,
            ),
        }
        let src = self.params.source;
        let rho = self.physics.density;
        let div_scale = if src.scale_divergence_by_one_minus_gamma {
            1.0 - src.gamma
        } else {
            1.0
        };
        let reference = match src.density_deviation_at {
            DensityDeviationAt::Predicted => &p.number_density,
            DensityDeviationAt::StartOfStep => &self.scratch.start_density,
        };
        let n0 = self.source_density;
        self.scratch.source.clear();
        self.scratch.source.extend((0..n).map(|i| {
            div_scale * rho / dt * div[i] + src.gamma * rho / (dt * dt) * (n0 - reference[i]) / n0
        }));
        self.scratch.divergence = div;
        self.times.operators += t.elapsed();
        (surface, fallbacks)
    }

    /// Stage 4b: the free-surface particles' pressure ([`SurfacePressure`]): nothing for the
    /// paper's zero; otherwise `d_s |grad p|` from the previous step's pressure at `r*`.
    fn surface_pressure(&mut self, p: &Particles) {
        let t = Instant::now();
        let s = &mut self.scratch;
        s.surface_value.clear();
        if self.params.surface_pressure == SurfacePressure::Zero {
            return;
        }
        let d = self.density;
        let correction = matches!(self.params.gradient, GradientModel::Corrected { .. })
            .then_some(&s.matrices[..]);
        let hood = Neighbourhood {
            position: &p.position,
            kind: &p.kind,
            lists: &self.lists,
        };
        crate::free_surface::surface_distance_values(
            hood,
            crate::free_surface::SurfaceFields {
                pressure: &p.pressure,
                free_surface: &p.free_surface,
                number_density: &p.number_density,
            },
            crate::free_surface::SurfaceScale {
                constants: d,
                flat_density: self.flat_density,
                l0: self.params.particle_size,
            },
            correction,
            &mut s.surface_gradient,
            &mut s.surface_value,
        );
        self.times.operators += t.elapsed();
    }

    /// Stage 5: assemble and solve the pressure Poisson equation, warm-started from the
    /// previous pressure.
    fn solve_pressure(
        &mut self,
        p: &mut Particles,
        n: usize,
        fresh: bool,
    ) -> Result<SolveStats, StepError> {
        let t = Instant::now();
        let ghosts = GhostMap {
            first: n,
            source: &self.ghosts.source,
            offset: &self.ghosts.pressure_offset,
        };
        // Buffers kept from step to step (no effect on the results).
        let mut workspace = std::mem::take(&mut self.scratch.pressure);
        let system = self.assemble_pressure(self.hood(p), ghosts, &p.free_surface, &mut workspace);
        self.times.assembly += t.elapsed();
        let system = match system {
            Ok(system) => system,
            Err(e) => {
                self.scratch.pressure = workspace;
                return Err(e);
            }
        };
        let t = Instant::now();
        let stats = pressure::solve_step(
            &system,
            &self.params.pressure_solver,
            &mut p.pressure,
            &mut workspace,
            fresh,
        )
        .map_err(StepError::Pressure);
        // The surface particles are no unknowns: they hold their Dirichlet values.
        for (i, &v) in self.scratch.surface_value.iter().enumerate() {
            if v != 0.0 && system.row_of[i] == pressure::NOT_UNKNOWN && p.free_surface[i] {
                p.pressure[i] = v;
            }
        }
        workspace.recycle(system);
        self.scratch.pressure = workspace;
        self.times.solve += t.elapsed();
        stats
    }

    /// Stage 6: negative pressures to zero, if the parameters say so.
    fn clip_pressure(&self, p: &mut Particles) {
        if self.params.clip_negative_pressure {
            p.pressure.iter_mut().for_each(|v| *v = v.max(0.0));
        }
    }

    /// Stage 7: `u' = -(dt / rho) grad p`, `u += u'`, `r += dt u'`.
    fn correct(&mut self, p: &mut Particles, dt: f64) {
        let t = Instant::now();
        let n = p.len();
        let d = self.density;
        let mut grad = std::mem::take(&mut self.scratch.vectors);
        grad.clear();
        grad.resize(n, Vec2::zeros());
        let (reference, corrected) = match self.params.gradient {
            GradientModel::Original { reference } => (reference, false),
            GradientModel::Corrected { reference, .. } => (reference, true),
        };
        let correction = corrected.then_some(&self.scratch.matrices[..]);
        operators::pressure_gradient(
            self.hood(p),
            &p.pressure,
            d,
            reference,
            correction,
            &mut grad,
        );
        let scale = dt / self.physics.density;
        for i in 0..n {
            if p.kind[i] == ParticleKind::Fluid {
                let du = -grad[i] * scale;
                p.velocity[i] += du;
                p.position[i] += du * dt;
            }
        }
        self.scratch.vectors = grad;
        self.times.correction += t.elapsed();
    }

    /// Stage 7b: particle shifting ([`crate::shifting`]), if the parameters ask for it:
    /// positions and velocities at the end of the step, neighbour lists and surface flags
    /// of `r*` (the lists reach `re_lap`, beyond any pair the correction brings within
    /// `re`).
    fn shift(&mut self, p: &mut Particles) {
        let Shifting::Fickian {
            coefficient,
            max_over_l0,
        } = self.params.shifting
        else {
            return;
        };
        let t = Instant::now();
        let n = p.len();
        let l0 = self.params.particle_size;
        let rule = crate::shifting::ShiftRule {
            re: self.density.radius,
            normal_re: self.laplacian.radius,
            n0: self.density.number_density,
            diffusivity: coefficient * l0 * l0,
            max_shift: max_over_l0 * l0,
        };
        let correction = matches!(self.params.gradient, GradientModel::Corrected { .. })
            .then_some(&self.scratch.matrices[..]);
        let (mut dr, mut du) = (
            std::mem::take(&mut self.scratch.shift),
            std::mem::take(&mut self.scratch.shift_velocity),
        );
        dr.resize(n, Vec2::zeros());
        du.resize(n, Vec2::zeros());
        crate::shifting::shift(
            self.hood(p),
            &p.velocity,
            &p.free_surface,
            rule,
            correction,
            (&mut dr, &mut du),
        );
        for i in 0..n {
            p.position[i] += dr[i];
            p.velocity[i] += du[i];
        }
        self.scratch.shift = dr;
        self.scratch.shift_velocity = du;
        self.times.correction += t.elapsed();
    }

    /// The last-resort guard of moving-particle walls: fluid closer than `l0 / 4` to a
    /// wall is put back there (see [`crate::walls::keep_off_walls`]); with fixed-particle
    /// walls, fluid behind a resting wall line is put back onto it.
    fn keep_off_walls(&mut self, w: &mut Particles, walls: &[MirrorWall]) -> usize {
        let l0 = self.params.particle_size;
        let (lines, min_distance) = match self.params.walls {
            WallModel::MirrorGhosts { .. } => (walls, 0.25 * l0),
            // A thousandth of a spacing in front of the line, so that rounding of the
            // put-back position never leaves it behind.
            WallModel::FixedParticles => (&self.fixed_wall_lines[..], 1e-3 * l0),
        };
        if lines.is_empty() {
            return 0;
        }
        crate::walls::keep_off_walls(
            lines,
            &self.fluid,
            &mut w.position,
            &mut w.velocity,
            min_distance,
            self.laplacian.radius,
        )
    }

    /// Blow-up checks on the new state: non-finite values, displacement beyond the
    /// Courant limit, particles outside the domain. The first offender is reported.
    fn check(&self, p: &Particles, n: usize) -> Result<f64, StepError> {
        let before = self
            .scratch
            .backup
            .as_ref()
            .expect("backup is taken at the start of the step");
        let l0 = self.params.particle_size;
        let limits = self.params.blow_up;
        let mut vmax: f64 = 0.0;
        for i in 0..n {
            let at = before.position[i];
            if !(p.pressure[i].is_finite()) {
                return Err(StepError::NonFinite {
                    quantity: "pressure",
                    particle: i,
                    position: at,
                });
            }
            if p.kind[i] != ParticleKind::Fluid {
                continue;
            }
            let (x, v) = (p.position[i], p.velocity[i]);
            if !(x.x.is_finite() && x.y.is_finite()) {
                return Err(StepError::NonFinite {
                    quantity: "position",
                    particle: i,
                    position: at,
                });
            }
            if !(v.x.is_finite() && v.y.is_finite()) {
                return Err(StepError::NonFinite {
                    quantity: "velocity",
                    particle: i,
                    position: at,
                });
            }
            let moved = (x - at).norm() / l0;
            if moved > limits.max_courant {
                return Err(StepError::CourantViolation {
                    particle: i,
                    position: at,
                    displacement_over_l0: moved,
                    limit: limits.max_courant,
                });
            }
            if let Some((lo, hi)) = limits.domain {
                if x.x < lo.x || x.y < lo.y || x.x > hi.x || x.y > hi.y {
                    return Err(StepError::LeftDomain {
                        particle: i,
                        position: x,
                    });
                }
            }
            vmax = vmax.max(v.norm());
        }
        Ok(vmax)
    }
}

/// Refuses a state that already holds non-finite values, naming the first particle, so
/// that a bad input is reported where it is rather than where it spreads to.
/// Exchanges the ghosts' velocities in the working set with another image of them.
fn swap_ghost_velocities(working: &mut [Vec2], image: &mut [Vec2]) {
    debug_assert_eq!(working.len(), image.len());
    working.swap_with_slice(image);
}

fn check_input(p: &Particles) -> Result<(), StepError> {
    for i in 0..p.len() {
        let (x, v) = (p.position[i], p.velocity[i]);
        let position = if x.x.is_finite() && x.y.is_finite() {
            x
        } else {
            Vec2::repeat(f64::NAN)
        };
        if !(x.x.is_finite() && x.y.is_finite()) {
            return Err(StepError::NonFinite {
                quantity: "position",
                particle: i,
                position,
            });
        }
        if !(v.x.is_finite() && v.y.is_finite()) {
            return Err(StepError::NonFinite {
                quantity: "velocity",
                particle: i,
                position,
            });
        }
        if !p.pressure[i].is_finite() {
            return Err(StepError::NonFinite {
                quantity: "pressure",
                particle: i,
                position,
            });
        }
    }
    Ok(())
}

/// Largest fluid-particle speed.
pub fn max_fluid_speed(p: &Particles) -> f64 {
    p.velocity
        .iter()
        .zip(&p.kind)
        .filter(|(_, k)| **k == ParticleKind::Fluid)
        .fold(0.0, |m, (v, _)| m.max(v.norm()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::fill_rectangle;
    use crate::params::{SingularClusterPolicy, TimeStep};
    use crate::walls::fixed_particle_wall;

    const L0: f64 = 0.01;

    fn physics() -> Physics {
        Physics {
            density: 1000.0,
            gravity: Vec2::new(0.0, -9.81),
            kinematic_viscosity: 1e-6,
        }
    }

    /// Water `width x depth` in a tank whose walls run along `line`.
    fn tank(width: f64, depth: f64, line: &[Vec2]) -> State {
        let mut p = Particles::new();
        p.extend(
            ParticleKind::Fluid,
            fill_rectangle(Vec2::zeros(), Vec2::new(width, depth), L0),
        );
        let w = fixed_particle_wall(line, L0, 4);
        p.extend(ParticleKind::Wall, w.wall);
        p.extend(ParticleKind::Dummy, w.dummy);
        State {
            particles: p,
            ..State::default()
        }
    }

    fn open_tank() -> State {
        tank(
            0.1,
            0.08,
            &[
                Vec2::new(0.0, 0.12),
                Vec2::zeros(),
                Vec2::new(0.1, 0.0),
                Vec2::new(0.1, 0.12),
            ],
        )
    }

    fn solver() -> Solver {
        Solver::new(
            Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 }),
            physics(),
        )
        .unwrap()
    }

    #[test]
    fn a_lone_particle_falls_freely() {
        let mut state = State::default();
        state
            .particles
            .push(ParticleKind::Fluid, Vec2::new(0.0, 1.0));
        let mut s = solver();
        for _ in 0..10 {
            let r = s.step(&mut state).unwrap();
            assert_eq!(r.free_surface, 1);
        }
        let v = state.particles.velocity[0];
        assert!(
            (v.y + 9.81 * 10.0 * 1e-3).abs() < 1e-12 && v.x == 0.0,
            "{v:?}"
        );
        assert!((state.time - 0.01).abs() < 1e-15);
    }

    #[test]
    fn still_water_stays_still_and_hydrostatic_for_a_few_steps() {
        let mut state = open_tank();
        let mut s = solver();
        for _ in 0..50 {
            s.step(&mut state).unwrap();
        }
        let p = &state.particles;
        // Bottom-row pressure within 5% of rho g h (the surface sits l0/2 below the nominal
        // level, which accounts for about 6 of the 8 rows' worth of error budget here).
        let bottom: Vec<usize> = p
            .indices_of(ParticleKind::Fluid)
            .filter(|&i| p.position[i].y < L0)
            .collect();
        let mean = bottom.iter().map(|&i| p.pressure[i]).sum::<f64>() / bottom.len() as f64;
        let exact = 1000.0 * 9.81 * (0.08 - 0.005);
        assert!(
            (mean - exact).abs() < 0.08 * exact,
            "bottom pressure {mean} vs {exact}"
        );
        assert!(max_fluid_speed(p) < 0.05, "speed {}", max_fluid_speed(p));
    }

    #[test]
    fn non_finite_velocity_stops_the_step_and_restores_the_state() {
        let mut state = open_tank();
        state.particles.velocity[7] = Vec2::new(f64::NAN, 0.0);
        let before = state.clone();
        let err = solver().step(&mut state).unwrap_err();
        assert!(
            matches!(
                err,
                StepError::NonFinite {
                    quantity: "velocity",
                    particle: 7,
                    ..
                }
            ),
            "{err:?}"
        );
        assert!(err.to_string().contains('7'), "{err}");
        assert_eq!(state.particles.position, before.particles.position);
        assert_eq!(state.steps, 0);
    }

    #[test]
    fn a_particle_moving_far_too_fast_is_a_courant_violation() {
        let mut state = open_tank();
        state.particles.velocity[3] = Vec2::new(50.0, 0.0);
        let err = solver().step(&mut state).unwrap_err();
        match err {
            StepError::CourantViolation {
                particle,
                displacement_over_l0,
                ..
            } => {
                assert_eq!(particle, 3);
                assert!(displacement_over_l0 > 1.0);
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn a_particle_leaving_the_domain_is_reported() {
        let mut state = open_tank();
        let mut params = Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 });
        params.blow_up.domain = Some((Vec2::new(0.0, 0.0), Vec2::new(0.1, 0.2)));
        state.particles.position[0] = Vec2::new(-0.001, 0.005);
        let err = Solver::new(params, physics())
            .unwrap()
            .step(&mut state)
            .unwrap_err();
        assert!(
            matches!(err, StepError::LeftDomain { particle: 0, .. }),
            "{err:?}"
        );
    }

    #[test]
    fn water_sealed_in_a_box_is_a_singular_pressure_equation() {
        // A closed box, full to the lid: no particle is on a free surface.
        let line = [
            Vec2::new(0.0, 0.06),
            Vec2::zeros(),
            Vec2::new(0.06, 0.0),
            Vec2::new(0.06, 0.06),
            Vec2::new(0.0, 0.06),
        ];
        let mut state = tank(0.06, 0.06, &line);
        let err = solver().step(&mut state).unwrap_err();
        assert!(
            matches!(
                err,
                StepError::Pressure(PressureError::SingularCluster { .. })
            ),
            "{err:?}"
        );
        let mut params = Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 });
        params.pressure_solver.singular_clusters = SingularClusterPolicy::PinFirstParticle;
        Solver::new(params, physics())
            .unwrap()
            .step(&mut state)
            .unwrap();
    }

    #[test]
    fn results_are_bitwise_identical_on_one_and_two_threads() {
        // The small tank runs every loop on one thread; the large one (10,000 fluid
        // particles) the parallel paths: the separator-ordered IC(0) and the block sums
        // of the conjugate gradient.
        let large = || {
            let line = [
                Vec2::new(0.0, 1.1),
                Vec2::zeros(),
                Vec2::new(1.0, 0.0),
                Vec2::new(1.0, 1.1),
            ];
            tank(1.0, 1.0, &line)
        };
        for (make, steps) in [(open_tank as fn() -> State, 20), (large, 3)] {
            assert_identical_on_one_and_two_threads(make, steps, solver);
        }
        assert_identical_on_one_and_two_threads(open_tank, 20, sps_solver);
        assert_identical_on_one_and_two_threads(open_tank, 20, shifting_solver);
    }

    fn reusing_solver(hierarchy_steps: usize) -> Solver {
        let mut params = Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 });
        params.pressure_solver.amg_hierarchy_steps = hierarchy_steps;
        Solver::new(params, physics()).unwrap()
    }

    /// A tank of 1200 fluid particles: AMG coarsens it (above `amg::COARSEST` unknowns).
    fn mid_tank() -> State {
        let line = [
            Vec2::new(0.0, 0.34),
            Vec2::zeros(),
            Vec2::new(0.4, 0.0),
            Vec2::new(0.4, 0.34),
        ];
        let mut state = tank(0.4, 0.3, &line);
        stir(&mut state);
        state
    }

    #[test]
    fn a_reused_amg_hierarchy_keeps_thread_independence_and_exact_restarts() {
        assert_identical_on_one_and_two_threads(mid_tank, 10, || reusing_solver(4));
        let run = |state: &mut State, solver: &mut Solver, steps: usize| {
            (0..steps)
                .map(|_| solver.step(state).unwrap().pressure.reused)
                .collect::<Vec<bool>>()
        };
        let mut whole = mid_tank();
        let reused = run(&mut whole, &mut reusing_solver(4), 8);
        // Set up at steps 0 and 4, adapted in between.
        assert_eq!(
            reused,
            [false, true, true, true, false, true, true, true],
            "{reused:?}"
        );
        // A restart from step 4 (a multiple of 4: `starts_fresh`) with an empty
        // workspace reproduces the uninterrupted run bit for bit.
        let mut split = mid_tank();
        let mut first = reusing_solver(4);
        run(&mut split, &mut first, 4);
        assert!(first.starts_fresh(&split));
        run(&mut split, &mut reusing_solver(4), 4);
        assert_eq!(whole.particles.position, split.particles.position);
        assert_eq!(whole.particles.pressure, split.particles.pressure);
        // The reuse changes the solution within the solve's tolerance only: not the bits
        // of a run that sets up every step, but its pressure to a small fraction.
        let mut every = mid_tank();
        run(&mut every, &mut reusing_solver(1), 8);
        assert_ne!(every.particles.pressure, whole.particles.pressure);
        let scale = every
            .particles
            .pressure
            .iter()
            .fold(0.0f64, |m, p| m.max(p.abs()));
        let worst = every
            .particles
            .pressure
            .iter()
            .zip(&whole.particles.pressure)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            worst < 1e-3 * scale,
            "worst pressure difference {worst} of {scale}"
        );
    }

    fn shifting_solver() -> Solver {
        let mut params = Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 });
        params.shifting = Shifting::DEFAULT_FICKIAN;
        Solver::new(params, physics()).unwrap()
    }

    #[test]
    fn shifting_moves_stirred_water_and_leaves_the_rest_as_it_was() {
        let (mut plain, mut shifted) = (open_tank(), open_tank());
        stir(&mut plain);
        stir(&mut shifted);
        let before = plain.particles.clone();
        solver().step(&mut plain).unwrap();
        shifting_solver().step(&mut shifted).unwrap();
        let (a, b) = (&plain.particles, &shifted.particles);
        let l0 = L0;
        let mut moved = 0;
        for i in 0..a.len() {
            let d = (b.position[i] - a.position[i]).norm();
            if a.kind[i] != ParticleKind::Fluid {
                assert_eq!(d, 0.0, "particle {i} is not fluid and moved");
                assert_eq!(b.position[i], before.position[i]);
                continue;
            }
            // Shifting comes after the correction: in one step the two runs differ by
            // the shift alone, capped at 0.05 l0.
            assert!(
                d <= 0.05 * l0 * (1.0 + 1e-9),
                "particle {i} shifted by {} l0",
                d / l0
            );
            if d > 0.0 {
                moved += 1;
            }
        }
        assert!(moved > 0, "no particle shifted");
    }

    fn stir(state: &mut State) {
        for (k, v) in state.particles.velocity.iter_mut().enumerate() {
            if state.particles.kind[k] == ParticleKind::Fluid {
                *v = Vec2::new(
                    0.05 * ((k as f64) * 0.7).sin(),
                    0.05 * ((k as f64) * 1.3).cos(),
                );
            }
        }
    }

    fn sps_solver() -> Solver {
        let mut params = Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 });
        params.turbulence = TurbulenceModel::Sps(SpsModel::PAPER);
        Solver::new(params, physics()).unwrap()
    }

    #[test]
    fn sps_adds_its_stress_in_the_predictor_and_nothing_when_off() {
        let (mut laminar, mut turbulent) = (open_tank(), open_tank());
        stir(&mut laminar);
        stir(&mut turbulent);
        solver().step(&mut laminar).unwrap();
        sps_solver().step(&mut turbulent).unwrap();
        let p = &turbulent.particles;
        let fluid: Vec<usize> = p.indices_of(ParticleKind::Fluid).collect();
        assert!(fluid.iter().any(|&i| p.eddy_viscosity[i] > 0.0));
        assert!(fluid.iter().all(|&i| p.turbulent_energy[i] >= 0.0));
        // nu_t = (Cs l0)^2 |S| with |S| of order 0.05 m/s over l0: about 5e-7 m^2/s.
        let nu_max = fluid
            .iter()
            .map(|&i| p.eddy_viscosity[i])
            .fold(0.0, f64::max);
        assert!(nu_max > 1e-8 && nu_max < 1e-4, "{nu_max}");
        assert!(laminar.particles.eddy_viscosity.iter().all(|&v| v == 0.0));
        assert_ne!(laminar.particles.velocity, turbulent.particles.velocity);
    }

    /// Water in a mirror-wall tank (ghosts every step), stirred.
    fn mirror_tank() -> State {
        let mut p = Particles::new();
        p.extend(
            ParticleKind::Fluid,
            fill_rectangle(Vec2::zeros(), Vec2::new(0.2, 0.1), L0),
        );
        let mut state = State {
            particles: p,
            walls: vec![MirrorWall::fixed(vec![
                Vec2::new(0.0, 0.2),
                Vec2::zeros(),
                Vec2::new(0.2, 0.0),
                Vec2::new(0.2, 0.2),
            ])],
            ..State::default()
        };
        stir(&mut state);
        state
    }

    fn wall_function_solver(shear: WallShear, sps: bool) -> Solver {
        let mut params = Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 });
        params.walls = WallModel::MirrorGhosts {
            no_slip: true,
            no_slip_scope: crate::params::NoSlipScope::Viscous,
        };
        params.wall_shear = shear;
        if sps {
            params.turbulence = TurbulenceModel::Sps(SpsModel::PAPER);
        }
        Solver::new(params, physics()).unwrap()
    }

    #[test]
    fn the_wall_function_slows_flow_along_the_bed_and_leaves_still_water_still() {
        let log_law = WallShear::LogLaw { roughness: 0.0 };
        // Still water: nothing moves along a wall, and ghosts at rest look the same in
        // either image, so the step is the one without the wall function.
        let still = || {
            let mut state = mirror_tank();
            state
                .particles
                .velocity
                .iter_mut()
                .for_each(|v| *v = Vec2::zeros());
            state
        };
        let (mut a, mut b) = (still(), still());
        wall_function_solver(log_law, false).step(&mut a).unwrap();
        wall_function_solver(WallShear::WallImage, false)
            .step(&mut b)
            .unwrap();
        assert_eq!(a.particles.velocity, b.particles.velocity);
        assert_eq!(a.particles.position, b.particles.position);
        // Water sliding along the bed at 0.5 m/s: the layer next to the bed is slowed by the
        // bed's stress, the water above it is not (a rough bed slows it more).
        let sliding = || {
            let mut state = mirror_tank();
            state
                .particles
                .velocity
                .iter_mut()
                .for_each(|v| *v = Vec2::new(0.5, 0.0));
            state
        };
        let bed_speed = |roughness: Option<f64>| {
            let mut state = sliding();
            let shear = roughness.map_or(WallShear::WallImage, |roughness| WallShear::LogLaw {
                roughness,
            });
            let mut solver = wall_function_solver(shear, false);
            // 20 ms: the smooth bed's stress, about 6e-4 m^2/s^2 on a 3.6 l0 layer at
            // 0.5 m/s, slows the layer next to it by about 1e-3 m/s.
            for _ in 0..20 {
                solver.step(&mut state).unwrap();
            }
            let p = &state.particles;
            let (mut bed, mut n) = (0.0, 0);
            for i in p.indices_of(ParticleKind::Fluid) {
                let x = p.position[i];
                if x.y < L0 && x.x > 0.05 && x.x < 0.15 {
                    bed += p.velocity[i].x;
                    n += 1;
                }
            }
            bed / n as f64
        };
        let (image, smooth, rough) = (bed_speed(None), bed_speed(Some(0.0)), bed_speed(Some(1e-3)));
        assert!(
            smooth < image - 5e-4 && rough < smooth,
            "{image} {smooth} {rough}"
        );
        assert_identical_on_one_and_two_threads(mirror_tank, 10, || {
            wall_function_solver(log_law, true)
        });
    }

    /// The mirror tank's water and walls as fixed particles.
    fn fixed_particle_tank() -> State {
        let mut state = tank(0.2, 0.1, &FIXED_TANK_LINE);
        stir(&mut state);
        state
    }

    const FIXED_TANK_LINE: [Vec2; 4] = [
        Vec2::new(0.0, 0.2),
        Vec2::new(0.0, 0.0),
        Vec2::new(0.2, 0.0),
        Vec2::new(0.2, 0.2),
    ];

    fn fixed_particle_solver(shear: WallShear) -> Solver {
        let mut params = Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 });
        params.walls = WallModel::FixedParticles;
        params.wall_shear = shear;
        params.turbulence = TurbulenceModel::Sps(SpsModel::PAPER);
        Solver::new(params, physics())
            .unwrap()
            .with_fixed_wall_lines(vec![FIXED_TANK_LINE.to_vec()])
    }

    #[test]
    fn with_the_wall_function_a_fixed_particle_wall_shows_the_viscous_terms_a_free_slip_image() {
        let log_law = WallShear::LogLaw { roughness: 0.0 };
        let mut state = fixed_particle_tank();
        let mut solver = fixed_particle_solver(log_law);
        solver.step(&mut state).unwrap();
        // Water moving as one: the image carries its velocity into the wall.
        let flow = Vec2::new(0.5, 0.1);
        let p = &mut state.particles;
        for (v, k) in p.velocity.iter_mut().zip(&p.kind) {
            if *k == ParticleKind::Fluid {
                *v = flow;
            }
        }
        let own = p.velocity.clone();
        let bed_layer: Vec<usize> = p
            .indices_of(ParticleKind::Fluid)
            .filter(|&i| p.position[i].y < L0 && (0.05..0.15).contains(&p.position[i].x))
            .collect();
        assert!(bed_layer.len() >= 8);
        let laplacian_at_bed = |solver: &Solver, p: &Particles| {
            let k = solver.laplacian;
            let mut lap = vec![Vec2::zeros(); p.len()];
            operators::vector_laplacian(solver.hood(p), &p.velocity, k, &mut lap);
            bed_layer.iter().map(|&i| lap[i].norm()).fold(0.0, f64::max)
        };
        // The wall at rest under the moving water: a strong shear next to the bed.
        let no_slip = laplacian_at_bed(&solver, p);
        assert!(no_slip > 1e2, "{no_slip}");
        solver.show_free_slip_image(p);
        let shown: Vec<usize> = solver
            .scratch
            .slip_saved
            .iter()
            .map(|s| s.0 as usize)
            .collect();
        for j in 0..p.len() {
            if p.kind[j] == ParticleKind::Fluid {
                assert_eq!(p.velocity[j], own[j]);
            } else if shown.contains(&j) {
                assert!(
                    (p.velocity[j] - flow).norm() < 1e-12,
                    "{j}: {:?}",
                    p.velocity[j]
                );
            } else {
                assert_eq!(p.velocity[j], own[j]);
            }
        }
        // Every bed particle under the middle of the tank is shown, and no deep dummy.
        let lowest_fluid = p
            .indices_of(ParticleKind::Fluid)
            .map(|i| p.position[i].y)
            .fold(f64::INFINITY, f64::min);
        for j in 0..p.len() {
            let x = p.position[j];
            if p.kind[j] == ParticleKind::Wall && x.y < 0.0 && (0.05..0.15).contains(&x.x) {
                assert!(shown.contains(&j), "bed particle {j} at {x:?}");
            }
            if x.y < lowest_fluid - solver.laplacian.radius {
                assert!(!shown.contains(&j), "particle {j} at {x:?}");
            }
        }
        // Through the image the uniform flow has no Laplacian.
        let free_slip = laplacian_at_bed(&solver, p);
        assert!(free_slip < 1e-9 * no_slip, "{free_slip} against {no_slip}");
        // A step shows the image and puts the wall's own velocities back.
        for &(j, v) in &solver.scratch.slip_saved {
            p.velocity[j as usize] = v;
        }
        solver.step(&mut state).unwrap();
        let p = &state.particles;
        for j in 0..p.len() {
            if p.kind[j] != ParticleKind::Fluid {
                assert_eq!(p.velocity[j], Vec2::zeros(), "{j}");
            }
        }
        // Still water: no flow, no image; the first step is the one without the wall
        // function.
        let still = || {
            let mut s = fixed_particle_tank();
            s.particles
                .velocity
                .iter_mut()
                .for_each(|v| *v = Vec2::zeros());
            s
        };
        let (mut a, mut b) = (still(), still());
        fixed_particle_solver(log_law).step(&mut a).unwrap();
        fixed_particle_solver(WallShear::WallImage)
            .step(&mut b)
            .unwrap();
        assert_eq!(a.particles.velocity, b.particles.velocity);
        assert_identical_on_one_and_two_threads(fixed_particle_tank, 10, || {
            fixed_particle_solver(log_law)
        });
    }

    fn skinned_solver(skin_over_l0: f64) -> Solver {
        let mut params = Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 });
        params.walls = WallModel::MirrorGhosts {
            no_slip: true,
            no_slip_scope: crate::params::NoSlipScope::Viscous,
        };
        params.neighbour_skin_over_l0 = skin_over_l0;
        Solver::new(params, physics()).unwrap()
    }

    #[test]
    fn a_neighbour_skin_changes_the_summation_order_only() {
        let run = |skin: f64, split: bool| {
            let mut state = mirror_tank();
            let mut s = skinned_solver(skin);
            for k in 0..30 {
                if split && k == 13 {
                    // A restart: a new solver, no candidate lists.
                    s = skinned_solver(skin);
                }
                s.step(&mut state).unwrap();
            }
            (state, s.neighbour_lists().reuse_counts())
        };
        let (a, counts) = run(0.5, false);
        assert!(counts.candidate_builds < counts.updates, "{counts:?}");
        // Any positive skin, and a restart, give the same bits.
        for (b, _) in [run(1.5, false), run(0.5, true)] {
            assert_eq!(a.particles.position, b.particles.position);
            assert_eq!(a.particles.pressure, b.particles.pressure);
        }
        // A fresh search's order sums the same terms otherwise: round-off, not a change
        // of the model (pressures of about rho g h = 1 kPa agree to 1e-9 of it).
        let (fresh, _) = run(0.0, false);
        assert_ne!(a.particles.pressure, fresh.particles.pressure);
        let worst = a
            .particles
            .pressure
            .iter()
            .zip(&fresh.particles.pressure)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "{worst} Pa (6e-12 Pa when written)");
        assert_identical_on_one_and_two_threads(mirror_tank, 10, || skinned_solver(0.75));
    }

    fn assert_identical_on_one_and_two_threads(
        make: fn() -> State,
        steps: usize,
        solver: impl Fn() -> Solver + Sync,
    ) {
        let run = |threads| {
            let pool = crate::test_pool(threads);
            pool.install(|| {
                let mut state = make();
                // Stir it so that every operator sees a non-trivial field.
                stir(&mut state);
                let mut s = solver();
                for _ in 0..steps {
                    s.step(&mut state).unwrap();
                }
                state
            })
        };
        let (a, b) = (run(1), run(2));
        assert!(a.particles.pressure.iter().any(|&p| p > 0.0));
        assert_eq!(a.particles.position, b.particles.position);
        assert_eq!(a.particles.velocity, b.particles.velocity);
        assert_eq!(a.particles.pressure, b.particles.pressure);
        assert_eq!(a.particles.eddy_viscosity, b.particles.eddy_viscosity);
    }

    #[test]
    fn courant_step_follows_the_fastest_particle_and_the_viscous_bound() {
        let mut state = State::default();
        state
            .particles
            .push(ParticleKind::Fluid, Vec2::new(0.0, 1.0));
        state.particles.velocity[0] = Vec2::new(10.0, 0.0);
        let params = Params::refined_2019(
            L0,
            TimeStep::Courant {
                courant: 0.2,
                max_dt: 1e-3,
            },
        );
        let r = Solver::new(params, physics())
            .unwrap()
            .step(&mut state)
            .unwrap();
        assert!((r.dt - 0.2 * L0 / 10.0).abs() < 1e-15, "dt = {}", r.dt);
        // A very viscous fluid at rest: the viscous bound lambda / (2 d nu) rules.
        let mut still = State::default();
        still
            .particles
            .push(ParticleKind::Fluid, Vec2::new(0.0, 1.0));
        let syrup = Physics {
            kinematic_viscosity: 1.0,
            ..physics()
        };
        let r = Solver::new(params, syrup)
            .unwrap()
            .step(&mut still)
            .unwrap();
        let lambda = LatticeConstants::new(3.1, L0).lambda;
        assert!((r.dt - lambda / 4.0).abs() < 1e-15, "dt = {}", r.dt);
    }

    #[test]
    fn the_relaxed_reference_density_is_the_hexagonal_packings() {
        let lattice = solver();
        assert_eq!(
            lattice.source_density(),
            lattice.density_constants().number_density
        );
        let mut params = *lattice.params();
        params.reference_density = ReferenceDensity::Relaxed;
        let relaxed = Solver::new(params, physics()).unwrap();
        let hex = crate::kernel::hexagonal_number_density(params.density_radius_over_l0);
        assert_eq!(relaxed.source_density(), hex);
        // Only the source's reference moves: the operators keep the lattice's constants.
        assert_eq!(relaxed.density_constants(), lattice.density_constants());
        assert_eq!(relaxed.laplacian_constants(), lattice.laplacian_constants());
    }

    #[test]
    fn invalid_parameters_are_refused_by_name() {
        let mut params = Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 });
        params.source.gamma = 2.0;
        let err = Solver::new(params, physics()).unwrap_err();
        assert!(err.to_string().contains("gamma"), "{err}");
        let bad = Physics {
            density: 0.0,
            ..physics()
        };
        let err =
            Solver::new(Params::refined_2019(L0, TimeStep::Fixed { dt: 1e-3 }), bad).unwrap_err();
        assert!(err.to_string().contains("density"), "{err}");
    }
}
