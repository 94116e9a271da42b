//! The wall model: how the water meets a wall (METHOD.md section 5).
//!
//! Two treatments of a wall line, chosen per scene:
//! - [`mirror`]: moving-particle walls (the paper's Fig. 2b), where every fluid particle
//!   near the wall gets a ghost mirrored across it (through a concave corner, a point
//!   reflection), with the no-slip or free-slip image of its velocity and the
//!   hydrostatically adjusted pressure; and the put-back that keeps particles in front
//!   of the wall ([`keep_off_walls`]).
//! - [`fixed`]: fixed-particle walls (PNU-MPS; the paper's Fig. 2a), a wall layer and
//!   dummy layers of lattice particles behind the line that take part in the operators.
//!
//! Either way the wall's shear on the water next to it is the image's (a no-slip mirror
//! image, or the wall particles' own velocity) or, where a scene asks for it, the bed's
//! stress of a wall function ([`shear`]), with the viscous terms seeing the free-slip
//! image.

pub mod fixed;
pub mod mirror;
pub mod shear;

pub use fixed::{fixed_particle_wall, FixedWall};
pub use mirror::{keep_off_walls, make_ghosts, GhostRule, Ghosts, MirrorWall};
