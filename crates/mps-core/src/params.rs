//! Physical inputs, numerical parameters, model switches and named presets.
//!
//! Physical inputs ([`Physics`]) have no defaults: a scene states them. Numerical choices
//! ([`Params`]) come from a named preset after the paper that defined them, and every
//! field is public so that a scene or an ablation study can change one at a time.

use crate::Vec2;
use serde::{Deserialize, Serialize};

/// Physical constants of a run. No defaults: every scene states them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Physics {
    /// Fluid density `rho` in kg/m^3.
    pub density: f64,
    /// Gravitational acceleration in m/s^2 (for example `(0, -9.81)`).
    pub gravity: Vec2,
    /// Kinematic viscosity `nu` in m^2/s.
    pub kinematic_viscosity: f64,
}

/// How the velocity divergence in the pressure source is computed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum DivergenceModel {
    /// Original MPS divergence (Koshizuka & Oka 1996; the paper's eq. 9).
    Original,
    /// Staggered divergence (the paper's eq. 10-11): Shepard-averaged velocity components
    /// at four face points `r_i +- offset e_x`, `r_i +- offset e_y`, differenced over
    /// `2 offset`. The paper's eq. 10 divides by `2 l0`, so the default offset is `l0`.
    Staggered {
        /// Face offset `delta` over `l0`.
        offset_over_l0: f64,
    },
}

/// Which reference pressure the gradient's pair differences use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum GradientReference {
    /// `p_hat_i`, the minimum over `i` and its neighbours (PNU-MPS; keeps every pair force
    /// repulsive, which suppresses clustering).
    MinimumPressure,
    /// `p_i` itself (consistent for linear fields, less stable).
    OwnPressure,
}

/// How the pressure gradient is computed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum GradientModel {
    /// Original MPS gradient, `(d/n0) sum (p_j - p_ref) r_ij w / r^2`.
    Original {
        /// Reference pressure.
        reference: GradientReference,
    },
    /// Corrected gradient (the paper's eq. 4, Khayyer & Gotoh 2011): the pair vector is
    /// multiplied by the inverse of the moment matrix `M_i`, which makes the gradient exact
    /// for linear fields. Falls back to the original form where `M_i` is near-singular.
    Corrected {
        /// Reference pressure.
        reference: GradientReference,
        /// Smallest determinant of `M_i` (normalised by `d/n0`) accepted for inversion.
        min_determinant: f64,
        /// Fewest neighbours (within the number-density radius) accepted for inversion.
        min_neighbours: u32,
    },
}

/// Wall boundary treatment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum WallModel {
    /// Fixed wall particles with dummy layers behind them (PNU-MPS; the paper's Fig. 2a).
    FixedParticles,
    /// Moving-particle walls: mirror ghosts of the fluid behind wall polylines (the
    /// paper's Fig. 2b; see [`crate::walls`]).
    MirrorGhosts {
        /// No-slip (`true`, the paper's choice) or free-slip ghost velocities.
        no_slip: bool,
        /// Which operators see the no-slip ghost velocity (when `no_slip`).
        no_slip_scope: NoSlipScope,
    },
}

/// Where a no-slip mirror wall's reversed tangential ghost velocity is used.
///
/// A no-slip mirror (`u_t -> 2 V_t - u_t`) is the right image for the viscous stress, but
/// it is not divergence-free: reflecting a flow `u(x)` along a bed that way gives the ghost
/// field a divergence of `-2 du_t/dx_t`, so that an operator reaching across the wall (the
/// velocity divergence of the pressure source, the collision model) reads a spurious
/// compression wherever the flow along the wall accelerates, and the pressure it answers
/// with speeds the flow along the wall. The free-slip image (`u_t` kept, the normal
/// component reflected) keeps a divergence-free field divergence-free.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum NoSlipScope {
    /// The viscous term only; every other operator sees the free-slip image (default).
    Viscous,
    /// Every operator (the project's earlier behaviour; kept for measurement).
    AllOperators,
}

/// The wall's shear on the water next to it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum WallShear {
    /// The wall image alone (the paper's): a no-slip mirror wall's reversed tangential
    /// ghost velocity in the viscous term and the SPS closure, the wall particles' own
    /// velocity with fixed-particle walls. How much the bed then slows the water depends
    /// on `l0` and on the closure, not on the bed.
    #[default]
    WallImage,
    /// The bed's stress from a wall function ([`crate::walls::shear`]): the larger of the
    /// laminar film's `3 nu U / h` and the depth-averaged log law's `u*^2` (Keulegan 1938;
    /// roughness length of Christoffersen & Jonsson 1985), on the fluid particles within
    /// `l0` of a wall. The mirror ghosts' viscous term and the SPS closure then see the
    /// free-slip image, so the wall's shear comes from this term alone (the wall particles
    /// of fixed-particle walls keep their own velocity in those operators).
    LogLaw {
        /// Nikuradse roughness `k_s` of the walls, metres (0: hydraulically smooth).
        roughness: f64,
    },
}

/// Turbulence closure.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TurbulenceModel {
    /// Laminar: molecular viscosity only.
    None,
    /// Sub-particle-scale stress (the paper's eq. 17-18; Gotoh, Shibahara & Sakai 2001),
    /// METHOD.md section 6: `nu_t = (Cs l0)^2 |S|`, `k = C_I l0^2 |S|^2`,
    /// `tau / rho = 2 nu_t S - (2/3) k I`, the velocity gradient and the stress
    /// divergence by the gradient model in force (corrected when it is), added in the
    /// predictor.
    Sps(SpsModel),
}

/// The SPS closure's constants (filter width `l0`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpsModel {
    /// Smagorinsky constant `Cs` (0.1 in the paper).
    pub smagorinsky: f64,
    /// `C_I` of the isotropic part, `k = C_I l0^2 |S|^2` (0.0066).
    pub isotropic: f64,
}

impl SpsModel {
    /// The paper's constants: `Cs = 0.1`, `C_I = 0.0066`.
    pub const PAPER: SpsModel = SpsModel {
        smagorinsky: 0.1,
        isotropic: 0.0066,
    };
}

/// Which number density the density-deviation term of the pressure source uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DensityDeviationAt {
    /// At the predicted positions `r*` (the usual MPS choice).
    Predicted,
    /// At the start of the step, `n^n`, as eq. 8 is written.
    StartOfStep,
}

/// The mixed pressure source (the paper's eq. 8; Tanaka & Masunaga 2010):
///
/// $$ \langle\nabla^2 p\rangle_i = (1-\gamma)\frac{\rho}{\Delta t}\langle\nabla\cdot u^*\rangle_i
///    + \gamma\frac{\rho}{\Delta t^2}\frac{n^0 - n_i}{n^0} $$
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PressureSource {
    /// Blending parameter `gamma` (0.01 to 0.05 recommended by Lee et al. 2011).
    pub gamma: f64,
    /// Whether the divergence term carries the factor `(1 - gamma)`.
    pub scale_divergence_by_one_minus_gamma: bool,
    /// Which number density the deviation term uses.
    pub density_deviation_at: DensityDeviationAt,
}

/// How free-surface particles are detected (eq. 15-16).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FreeSurfaceRule {
    /// `beta1`: surface when `n_i < beta1 n0` (0.91 in the paper).
    pub density_ratio: f64,
    /// `beta2`: surface when `N_i < beta2 N0` (0.86 in the paper).
    pub count_ratio: f64,
    /// Whether both tests must hold (`true`, the default) or either suffices.
    pub require_both: bool,
    /// Whether a fixed wall particle is flagged when either test holds, whatever
    /// `require_both` says (`false` by default: METHOD.md applies one rule to every
    /// particle). The waterline wall particle has N = 11 >= 0.86 N0 and is not flagged by
    /// the AND rule; flagging it measurably changes the fixed-wall hydrostatic tank (see
    /// the README), so the choice is a switch for the wall-treatment comparison.
    pub walls_by_either_test: bool,
    /// With mirror walls: the density test of eq. 15 reads each ghost closer than this
    /// many `l0` as if it stood at that distance (`Some(1.0)` in the presets: a ghost of a
    /// particle at the lattice's `l0 / 2` from the wall stands `l0` away; `None`: ghosts
    /// count at their true distance). A particle pressed against the wall at the tip of a
    /// shoreline wedge or a run-up sheet otherwise reads a full number density from its
    /// own ghost, is not flagged though it has air above it, and its pressure row, coupled
    /// weakly to the rest, answers the density term with a spike that throws it off the
    /// beach (18.7 kPa at the tip of a 1:20 beach's still-water shoreline).
    pub ghost_floor_over_l0: Option<f64>,
}

/// The anti-clustering collision model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollisionModel {
    /// Pairs closer than `distance_over_l0 * l0` that approach each other collide.
    pub distance_over_l0: f64,
    /// Coefficient of restitution `e`.
    pub restitution: f64,
}

/// Preconditioner of the conjugate-gradient pressure solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Preconditioner {
    /// Diagonal (Jacobi) scaling.
    Jacobi,
    /// Incomplete Cholesky with no fill, IC(0), on the matrix pattern.
    IncompleteCholesky,
    /// Smoothed-aggregation algebraic multigrid, one V-cycle per iteration (see
    /// `pressure::amg`).
    Amg,
}

/// The presets' largest stranded cluster solved as free surface: the particles of one
/// Laplacian neighbourhood of a square lattice (`N0` at `re = 3.1 l0`). A blob smaller than
/// that holds no interior in the pressure equation's sense; a larger one with no surface
/// is water sealed in by walls, a modelling error.
pub const STRANDED_AS_SURFACE: usize = 28;

/// What to do with a fluid cluster whose pressure equation has no Dirichlet row (it
/// touches no free surface), which makes the matrix singular.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SingularClusterPolicy {
    /// Stop the run with an error that names the cluster.
    Error,
    /// Pin the pressure of the cluster's lowest-index particle to zero.
    PinFirstParticle,
    /// A cluster of at most `max_particles` is water that touches only walls and the
    /// surface particles' air side: a film, a drop or the tip of a wedge at a shoreline,
    /// where the walls' ghosts or dummies fill the neighbourhood that the free-surface test
    /// of eq. 15-16 reads, so no particle of it is flagged. Its particles are free surface
    /// (`p = 0`). A larger cluster (water sealed in by walls) is an error as with
    /// [`SingularClusterPolicy::Error`].
    FreeSurface {
        /// The largest cluster treated as free surface.
        max_particles: usize,
    },
}

/// Parameters of the pressure solve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PressureSolver {
    /// Stop when `||b - A p|| <= relative_tolerance ||b||`.
    pub relative_tolerance: f64,
    /// Most iterations before the solve fails.
    pub max_iterations: usize,
    /// Preconditioner.
    pub preconditioner: Preconditioner,
    /// Policy for clusters without a Dirichlet row.
    pub singular_clusters: SingularClusterPolicy,
    /// Which conjugate-gradient loop runs.
    pub implementation: CgImplementation,
    /// Steps one AMG hierarchy serves. 1 (the default, and every validation case) sets it
    /// up for every step's matrix. `k > 1` sets it up at the steps whose count is a
    /// multiple of `k` and adapts it in between (new finest matrix, the prolongation's rows
    /// carried by particle, coarse levels kept: `pressure::solve_step`), and sets up
    /// sooner when a tenth of the unknowns would have no row, when a reused solve needed
    /// more than twice the iterations of its setup's (the next step sets up) or would need
    /// four times (this step sets up again). Faster where the setup weighs (large scenes),
    /// at the price of results that differ from `k = 1` by the flow's sensitivity to
    /// round-off (the solve's tolerance is the same). Only AMG reuses.
    pub amg_hierarchy_steps: usize,
}

impl PressureSolver {
    /// Whether the step from a state of `steps` steps sets up its preconditioner for its own
    /// matrix rather than adapting an earlier step's ([`PressureSolver::amg_hierarchy_steps`]):
    /// always with the default 1, else at multiples of it. A checkpoint of a state where
    /// this holds restarts bit for bit like the run that wrote it; elsewhere the restart
    /// sets up where the run adapted, and differs from it by round-off.
    pub fn sets_up_at(&self, steps: u64) -> bool {
        steps.is_multiple_of(self.amg_hierarchy_steps.max(1) as u64)
    }
}

/// Which conjugate-gradient loop solves the pressure equation. Both use the same
/// preconditioners and stopping rule; a test holds them to each other.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CgImplementation {
    /// The project's loop, with the vector updates fused into the matrix product and the
    /// residual norm, and block-ordered reductions (the default: about twice as fast per
    /// iteration at 40k unknowns, docs/decisions/2026-12-performance-measurements.md).
    Fused,
    /// faer's `matrix_free::conjugate_gradient` (a block CG).
    Faer,
}

/// Time-step control.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TimeStep {
    /// A fixed step in seconds. Validation cases use this: the `gamma / dt^2` term makes
    /// results depend on `dt`.
    Fixed {
        /// The step in seconds.
        dt: f64,
    },
    /// `dt = min(max_dt, courant l0 / max|u|, lambda / (2 d nu))`.
    Courant {
        /// Courant number `C` (0.2 is usual).
        courant: f64,
        /// Largest step in seconds.
        max_dt: f64,
    },
}

/// Limits whose breach means the run has blown up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlowUpLimits {
    /// Stop when a fluid particle moves more than this many `l0` in one step (a Courant
    /// number far beyond any stable run).
    pub max_courant: f64,
    /// Stop when a fluid particle leaves this box (lower corner, upper corner), if given.
    pub domain: Option<(Vec2, Vec2)>,
}

/// The pressure of the free-surface particles, the Dirichlet value of the pressure
/// equation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum SurfacePressure {
    /// `p = 0` at the surface particles' centres (the paper's method). Their centres lie
    /// half a spacing inside the water, so still water holds `p = rho g (eta - l0/2 - y)`
    /// (docs/hydrostatic.md, section 1).
    #[default]
    Zero,
    /// Zero pressure at the surface itself, a distance `d_s` outside the surface
    /// particle: `p_s = d_s |grad p|`, with `grad p` the corrected gradient (reference
    /// `p_i`, exact for linear fields) of the previous step's pressure at the predicted
    /// positions, and `d_s = (l0 / 2) min(1, n_i / n_flat)` (`n_flat` the number density of
    /// a particle in the top row of the square lattice). At a free surface `p` is constant
    /// along it, so `grad p` is normal to it and `d_s |grad p|` extrapolates the
    /// interior's pressure to zero at the surface, in still water `rho g l0 / 2`; in free
    /// fall (a jet, a drop) the gradient and so `p_s` vanish, and in a sparse splash or
    /// the tip of a thin sheet `d_s` shrinks with the number density.
    SurfaceDistance,
}

/// The reference number density of the pressure source's density-deviation term
/// (`n0` in `gamma rho / dt^2 (n0 - n_i) / n0`, eq. 8). The operators' normalisations
/// (the gradient's and divergence's `d / n0`, the Laplacian's `lambda`) and the free-surface
/// test keep the square lattice's constants whichever is chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReferenceDensity {
    /// The perfect square lattice's `n0` (METHOD.md section 1; the paper's method). The
    /// water rearranges into a disordered, locally hexagonal packing, which has this
    /// number density only when about 1% denser, so still water compacts by about 1% of
    /// its area (docs/hydrostatic.md, section 4).
    #[default]
    SquareLattice,
    /// The number density of the hexagonal lattice with the same particles per area
    /// ([`crate::kernel::hexagonal_number_density`]: 1.3% below the square lattice's at
    /// `re = 2.1 l0`): the packing the water relaxes to holds its nominal density.
    Relaxed,
}

/// Particle shifting after the correction step ([`crate::shifting`]; not in the paper).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum Shifting {
    /// No shifting (the paper's method).
    #[default]
    Off,
    /// Fickian shifting (Lind et al. 2012) with the free-surface treatment of Khayyer et
    /// al. (2017): `dr = -coefficient l0^2 grad C`, tangential on and next to the free
    /// surface, at most `max_over_l0 l0` a step, the velocity carried by its gradient.
    Fickian {
        /// Diffusivity per step over `l0^2`.
        coefficient: f64,
        /// Largest displacement of one step over `l0`.
        max_over_l0: f64,
    },
}

impl Shifting {
    /// The scene format's default strength: `coefficient = 0.03`, `max_over_l0 = 0.05`
    /// (measured against 0.003, 0.01 and 0.1: docs/recommended-model.md, section 5).
    pub const DEFAULT_FICKIAN: Shifting = Shifting::Fickian {
        coefficient: 0.03,
        max_over_l0: 0.05,
    };
}

/// The largest neighbour skin (`Params::neighbour_skin_over_l0`): beyond about one spacing
/// the candidates outgrow what the reuse saves
/// (docs/decisions/2026-12-performance-measurements.md).
pub const MAX_SKIN_OVER_L0: f64 = 3.0;

/// Every numerical choice of the solver. Build one from a preset and change fields.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Initial particle spacing `l0` in metres.
    pub particle_size: f64,
    /// Number-density radius `re_n / l0` (number density, free surface, gradient,
    /// divergence, corrective matrix, collision). 2.1 in the paper.
    pub density_radius_over_l0: f64,
    /// Laplacian radius `re_lap / l0` (pressure equation and viscosity). 3.1 by default.
    pub laplacian_radius_over_l0: f64,
    /// Divergence model of the pressure source.
    pub divergence: DivergenceModel,
    /// Pressure-gradient model.
    pub gradient: GradientModel,
    /// Wall treatment.
    pub walls: WallModel,
    /// Turbulence closure.
    pub turbulence: TurbulenceModel,
    /// The wall's shear on the water next to it (absent in older checkpoints: the wall
    /// image, as before the wall function existed).
    #[serde(default)]
    pub wall_shear: WallShear,
    /// Pressure source.
    pub source: PressureSource,
    /// Free-surface detection.
    pub free_surface: FreeSurfaceRule,
    /// Collision model, or `None` for no collisions.
    pub collision: Option<CollisionModel>,
    /// Whether negative pressures are clipped to zero after the solve.
    pub clip_negative_pressure: bool,
    /// The free-surface particles' pressure (absent in older checkpoints: the paper's
    /// zero).
    #[serde(default)]
    pub surface_pressure: SurfacePressure,
    /// The reference density of the pressure source's density term (absent in
    /// older checkpoints: the square lattice's).
    #[serde(default)]
    pub reference_density: ReferenceDensity,
    /// Particle shifting (absent in older checkpoints: off).
    #[serde(default)]
    pub shifting: Shifting,
    /// Pressure solve.
    pub pressure_solver: PressureSolver,
    /// Skin of the neighbour search's candidate lists over `l0` (0, the default: a fresh
    /// search twice a step). Above 0 the lists come from candidates within the search
    /// radius plus the skin, rebuilt once a particle has moved about half the skin, and
    /// every list is in ascending index order instead of a fresh build's cell order: the
    /// same neighbours, summed in another order (round-off; any positive skin gives the
    /// same bits). See [`crate::neighbours::NeighbourLists::update`] and
    /// docs/decisions/2026-12-performance-measurements.md. Absent in older checkpoints: 0.
    #[serde(default)]
    pub neighbour_skin_over_l0: f64,
    /// Time-step control.
    pub time_step: TimeStep,
    /// Blow-up detection.
    pub blow_up: BlowUpLimits,
}

impl Params {
    /// PNU-MPS (Lee, Park, Kim & Hwang 2011): original divergence, original gradient with
    /// `p_hat`, fixed-particle walls, mixed source with `gamma = 0.01`, the paper's
    /// free-surface parameters.
    pub fn pnu_mps_2011(particle_size: f64, time_step: TimeStep) -> Params {
        Params {
            particle_size,
            density_radius_over_l0: 2.1,
            laplacian_radius_over_l0: 3.1,
            divergence: DivergenceModel::Original,
            gradient: GradientModel::Original {
                reference: GradientReference::MinimumPressure,
            },
            walls: WallModel::FixedParticles,
            turbulence: TurbulenceModel::None,
            wall_shear: WallShear::WallImage,
            source: PressureSource {
                gamma: 0.01,
                scale_divergence_by_one_minus_gamma: true,
                density_deviation_at: DensityDeviationAt::Predicted,
            },
            free_surface: FreeSurfaceRule {
                density_ratio: 0.91,
                count_ratio: 0.86,
                require_both: true,
                walls_by_either_test: false,
                ghost_floor_over_l0: Some(1.0),
            },
            collision: Some(CollisionModel {
                distance_over_l0: 0.5,
                restitution: 0.2,
            }),
            clip_negative_pressure: true,
            surface_pressure: SurfacePressure::Zero,
            reference_density: ReferenceDensity::SquareLattice,
            shifting: Shifting::Off,
            pressure_solver: PressureSolver {
                relative_tolerance: 1e-5,
                max_iterations: 5000,
                // The paper does not name its linear solver. AMG takes 3-5 iterations at any
                // size; per step it is 1.25x-2.65x faster than IC(0) from 10k to 160k
                // unknowns, 3-5% on the 5-20k validation scenes, and 13% slower on a 1.6k
                // tank on two threads (docs/decisions/2026-12-performance-measurements.md).
                preconditioner: Preconditioner::Amg,
                singular_clusters: SingularClusterPolicy::FreeSurface {
                    max_particles: STRANDED_AS_SURFACE,
                },
                implementation: CgImplementation::Fused,
                amg_hierarchy_steps: 1,
            },
            neighbour_skin_over_l0: 0.0,
            time_step,
            blow_up: BlowUpLimits {
                max_courant: 1.0,
                domain: None,
            },
        }
    }

    /// Refined PNU-MPS (Water 2019, 11(3), 462, doi:10.3390/w11030462): PNU-MPS plus the staggered divergence
    /// (face offset `l0`) and the corrected gradient (reference `p_hat`).
    pub fn refined_2019(particle_size: f64, time_step: TimeStep) -> Params {
        Params {
            divergence: DivergenceModel::Staggered {
                offset_over_l0: 1.0,
            },
            gradient: GradientModel::Corrected {
                reference: GradientReference::MinimumPressure,
                min_determinant: 0.15,
                min_neighbours: 4,
            },
            ..Params::pnu_mps_2011(particle_size, time_step)
        }
    }

    /// This project's recommended model (docs/recommended-model.md, section 6):
    /// `refined_2019` plus the three options that hold still water, each measured on the
    /// suite's waves: the surface-distance free-surface pressure, the relaxed reference
    /// density, and Fickian particle shifting at its default strength.
    pub fn recommended_2026(particle_size: f64, time_step: TimeStep) -> Params {
        Params {
            surface_pressure: SurfacePressure::SurfaceDistance,
            reference_density: ReferenceDensity::Relaxed,
            shifting: Shifting::DEFAULT_FICKIAN,
            ..Params::refined_2019(particle_size, time_step)
        }
    }

    /// Checks that the parameters make sense, naming the first that does not.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} must be positive and finite, got {v}"))
            }
        };
        positive("particle_size", self.particle_size)?;
        let skin = self.neighbour_skin_over_l0;
        if !(skin.is_finite() && (0.0..=MAX_SKIN_OVER_L0).contains(&skin)) {
            return Err(format!(
                "neighbour_skin_over_l0 must be between 0 and {MAX_SKIN_OVER_L0}, got {skin}"
            ));
        }
        positive("density_radius_over_l0", self.density_radius_over_l0)?;
        positive("laplacian_radius_over_l0", self.laplacian_radius_over_l0)?;
        if let DivergenceModel::Staggered { offset_over_l0 } = self.divergence {
            positive("divergence offset_over_l0", offset_over_l0)?;
            if offset_over_l0 + self.density_radius_over_l0
                > self
                    .laplacian_radius_over_l0
                    .max(self.density_radius_over_l0)
                    + 1e-12
            {
                return Err(format!(
                    "staggered divergence offset {offset_over_l0} l0 plus the number-density radius \
                     must not exceed the neighbour-search radius {} l0",
                    self.laplacian_radius_over_l0.max(self.density_radius_over_l0)
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.source.gamma) {
            return Err(format!(
                "source gamma must be in [0, 1], got {}",
                self.source.gamma
            ));
        }
        positive(
            "pressure_solver.relative_tolerance",
            self.pressure_solver.relative_tolerance,
        )?;
        if self.pressure_solver.max_iterations == 0 {
            return Err("pressure_solver.max_iterations must be at least 1".into());
        }
        if self.pressure_solver.amg_hierarchy_steps == 0 {
            return Err("pressure_solver.amg_hierarchy_steps must be at least 1".into());
        }
        match self.time_step {
            TimeStep::Fixed { dt } => positive("time_step dt", dt)?,
            TimeStep::Courant { courant, max_dt } => {
                positive("time_step courant", courant)?;
                positive("time_step max_dt", max_dt)?;
            }
        }
        positive("blow_up.max_courant", self.blow_up.max_courant)?;
        if let TurbulenceModel::Sps(m) = self.turbulence {
            positive("turbulence sps smagorinsky", m.smagorinsky)?;
            if !(m.isotropic.is_finite() && m.isotropic >= 0.0) {
                return Err(format!(
                    "turbulence sps isotropic (C_I) must be finite and non-negative, got {}",
                    m.isotropic
                ));
            }
        }
        if let WallShear::LogLaw { roughness } = self.wall_shear {
            if !(roughness.is_finite() && roughness >= 0.0) {
                return Err(format!(
                    "wall_shear roughness must be finite and non-negative (metres), got {roughness}"
                ));
            }
        }
        if let Shifting::Fickian {
            coefficient,
            max_over_l0,
        } = self.shifting
        {
            positive("shifting coefficient", coefficient)?;
            positive("shifting max_over_l0", max_over_l0)?;
        }
        if let Some(c) = self.collision {
            positive("collision distance_over_l0", c.distance_over_l0)?;
            if !(0.0..=1.0).contains(&c.restitution) {
                return Err(format!(
                    "collision restitution must be in [0, 1], got {}",
                    c.restitution
                ));
            }
        }
        Ok(())
    }
}

impl Physics {
    /// Checks the physical constants, naming the first that makes no sense.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.density.is_finite() && self.density > 0.0) {
            return Err(format!(
                "density must be positive and finite, got {}",
                self.density
            ));
        }
        if !(self.gravity.x.is_finite() && self.gravity.y.is_finite()) {
            return Err(format!("gravity must be finite, got {:?}", self.gravity));
        }
        if !(self.kinematic_viscosity.is_finite() && self.kinematic_viscosity >= 0.0) {
            return Err(format!(
                "kinematic_viscosity must be non-negative and finite, got {}",
                self.kinematic_viscosity
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_differ_only_in_the_refinements() {
        let ts = TimeStep::Fixed { dt: 1e-3 };
        let a = Params::pnu_mps_2011(0.01, ts);
        let b = Params::refined_2019(0.01, ts);
        assert_eq!(a.source, b.source);
        assert_eq!(a.free_surface, b.free_surface);
        assert_ne!(a.divergence, b.divergence);
        assert_ne!(a.gradient, b.gradient);
        a.validate().unwrap();
        b.validate().unwrap();
        // The recommended model is refined_2019 with the three still-water options.
        let c = Params::recommended_2026(0.01, ts);
        c.validate().unwrap();
        assert_eq!(c.surface_pressure, SurfacePressure::SurfaceDistance);
        assert_eq!(c.reference_density, ReferenceDensity::Relaxed);
        assert_eq!(c.shifting, Shifting::DEFAULT_FICKIAN);
        let undone = Params {
            surface_pressure: b.surface_pressure,
            reference_density: b.reference_density,
            shifting: b.shifting,
            ..c
        };
        assert_eq!(undone, b);
    }

    #[test]
    fn validate_names_the_bad_field() {
        let mut p = Params::refined_2019(0.01, TimeStep::Fixed { dt: 1e-3 });
        p.particle_size = -1.0;
        assert!(p.validate().unwrap_err().contains("particle_size"));
        let mut p = Params::refined_2019(0.01, TimeStep::Fixed { dt: f64::NAN });
        assert!(p.validate().unwrap_err().contains("dt"));
        p.time_step = TimeStep::Fixed { dt: 1e-3 };
        p.divergence = DivergenceModel::Staggered {
            offset_over_l0: 2.0,
        };
        assert!(p.validate().unwrap_err().contains("offset"));
    }
}
