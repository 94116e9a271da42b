//! Neighbour search: a cell-linked list with cell size equal to the largest interaction
//! radius, giving each particle the list of particles within that radius in O(N).
//!
//! Order is deterministic: particles are binned into cells by a stable counting sort in
//! index order, and each list visits the 3x3 block of cells in a fixed order. The lists
//! therefore do not depend on the number of threads that built them.

use crate::Vec2;
use rayon::prelude::*;

/// Why a neighbour search could not run.
#[derive(Clone, Debug, PartialEq)]
pub enum NeighbourError {
    /// A particle position is NaN or infinite.
    NonFinitePosition {
        /// Index of the particle.
        particle: usize,
    },
    /// The particles spread over far more cells than there are particles, which means a
    /// particle has flown far from the rest (a blow-up).
    DomainTooLarge {
        /// Number of cells the bounding box would need.
        cells: u64,
        /// Lower corner of the bounding box.
        min: Vec2,
        /// Upper corner of the bounding box.
        max: Vec2,
    },
}

impl std::fmt::Display for NeighbourError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NeighbourError::NonFinitePosition { particle } => {
                write!(f, "particle {particle} has a non-finite position")
            }
            NeighbourError::DomainTooLarge { cells, min, max } => write!(
                f,
                "particles spread over {cells} cells (bounding box ({:.3}, {:.3}) to ({:.3}, {:.3}) m): \
                 a particle has left the scene",
                min.x, min.y, max.x, max.y
            ),
        }
    }
}

impl std::error::Error for NeighbourError {}

/// Neighbour lists in compressed rows: the neighbours of particle `i` are
/// `indices[offsets[i]..offsets[i + 1]]`, every particle `j != i` closer than `radius`.
#[derive(Clone, Debug, Default)]
pub struct NeighbourLists {
    radius: f64,
    offsets: Vec<usize>,
    indices: Vec<u32>,
    cell_start: Vec<u32>,
    cell_particles: Vec<u32>,
    cell_of: Vec<u32>,
    /// Each target's neighbours before packing, in slots sized by its block of cells.
    scratch: Vec<u32>,
}

/// Limit on cells per particle before the search calls the domain a blow-up (beyond a
/// floor of [`MIN_CELL_LIMIT`] cells, which small or sparse sets may use freely).
const MAX_CELLS_PER_PARTICLE: u64 = 256;
/// Cells any particle set may use (16M cells of 4 bytes: 64 MiB).
const MIN_CELL_LIMIT: u64 = 1 << 24;

impl NeighbourLists {
    /// Empty lists; [`NeighbourLists::build`] fills them.
    pub fn new() -> NeighbourLists {
        NeighbourLists::default()
    }

    /// The search radius of the last build.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Number of particles the lists were built for.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Whether the lists are empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Neighbours of particle `i` (empty for particles that were not targets).
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Total number of stored neighbour entries.
    pub fn entries(&self) -> usize {
        self.indices.len()
    }

    /// Rebuilds the lists for `positions`. Only particles with `is_target(i)` get a list
    /// (others, such as dummies, get an empty one), but every particle can be a neighbour.
    pub fn build(
        &mut self,
        positions: &[Vec2],
        radius: f64,
        is_target: impl Fn(usize) -> bool + Sync,
    ) -> Result<(), NeighbourError> {
        assert!(radius > 0.0, "neighbour radius must be positive");
        self.radius = radius;
        let n = positions.len();
        let mut lo = Vec2::repeat(f64::INFINITY);
        let mut hi = Vec2::repeat(f64::NEG_INFINITY);
        for (i, p) in positions.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(NeighbourError::NonFinitePosition { particle: i });
            }
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if n == 0 {
            self.offsets = vec![0];
            self.indices.clear();
            return Ok(());
        }
        let nx = ((hi.x - lo.x) / radius).floor() as u64 + 1;
        let ny = ((hi.y - lo.y) / radius).floor() as u64 + 1;
        let cells = nx * ny;
        if cells > (MAX_CELLS_PER_PARTICLE * n as u64).max(MIN_CELL_LIMIT) {
            return Err(NeighbourError::DomainTooLarge {
                cells,
                min: lo,
                max: hi,
            });
        }
        let (nx, ny) = (nx as usize, ny as usize);
        let cell = |p: &Vec2| -> (usize, usize) {
            let cx = (((p.x - lo.x) / radius) as usize).min(nx - 1);
            let cy = (((p.y - lo.y) / radius) as usize).min(ny - 1);
            (cx, cy)
        };

        // Stable counting sort of particles into cells.
        self.cell_of.clear();
        self.cell_of.extend(positions.iter().map(|p| {
            let (cx, cy) = cell(p);
            (cy * nx + cx) as u32
        }));
        self.cell_start.clear();
        self.cell_start.resize(nx * ny + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..nx * ny {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_particles.clear();
        self.cell_particles.resize(n, 0);
        {
            let mut fill = self.cell_start.clone();
            for (i, &c) in self.cell_of.iter().enumerate() {
                self.cell_particles[fill[c as usize] as usize] = i as u32;
                fill[c as usize] += 1;
            }
        }

        let grid = Grid {
            lo,
            radius,
            nx,
            ny,
            cell_start: &self.cell_start,
            cell_particles: &self.cell_particles,
        };
        // One distance pass: each target's slot of a scratch array is sized by the
        // particles of its 3x3 block of cells (an upper bound, without distances), filled
        // in parallel, then the found neighbours are packed into the lists in the same
        // order. (Counting first and filling second took two distance passes.)
        let bounds: Vec<u32> = (0..n)
            .into_par_iter()
            .map(|i| {
                if is_target(i) {
                    grid.block_size(positions, i)
                } else {
                    0
                }
            })
            .collect();
        let mut starts = Vec::with_capacity(n + 1);
        starts.push(0usize);
        for &b in &bounds {
            let last = *starts.last().unwrap();
            starts.push(last + b as usize);
        }
        self.scratch.clear();
        self.scratch.resize(*starts.last().unwrap(), 0);
        let mut slots: Vec<&mut [u32]> = Vec::with_capacity(n);
        let mut rest = &mut self.scratch[..];
        for &b in &bounds {
            let (head, tail) = rest.split_at_mut(b as usize);
            slots.push(head);
            rest = tail;
        }
        let counts: Vec<u32> = slots
            .into_par_iter()
            .enumerate()
            .map(|(i, out)| {
                let mut k = 0;
                if !out.is_empty() {
                    grid.visit(positions, i, |j| {
                        out[k] = j;
                        k += 1;
                    });
                }
                k as u32
            })
            .collect();
        self.offsets.clear();
        self.offsets.reserve(n + 1);
        self.offsets.push(0);
        for &c in &counts {
            let last = *self.offsets.last().unwrap();
            self.offsets.push(last + c as usize);
        }
        self.indices.clear();
        self.indices.resize(*self.offsets.last().unwrap(), 0);
        let mut lists: Vec<&mut [u32]> = Vec::with_capacity(n);
        let mut rest = &mut self.indices[..];
        for &c in &counts {
            let (head, tail) = rest.split_at_mut(c as usize);
            lists.push(head);
            rest = tail;
        }
        let scratch = &self.scratch;
        lists
            .into_par_iter()
            .with_min_len(1024)
            .enumerate()
            .for_each(|(i, out)| out.copy_from_slice(&scratch[starts[i]..starts[i] + out.len()]));
        Ok(())
    }
}

/// The binned particles of one build.
struct Grid<'a> {
    lo: Vec2,
    radius: f64,
    nx: usize,
    ny: usize,
    cell_start: &'a [u32],
    cell_particles: &'a [u32],
}

impl Grid<'_> {
    /// The number of particles in the 3x3 block of cells around `i` (including `i`):
    /// an upper bound on its neighbours.
    #[inline]
    fn block_size(&self, positions: &[Vec2], i: usize) -> u32 {
        let p = positions[i];
        let cx = (((p.x - self.lo.x) / self.radius) as usize).min(self.nx - 1);
        let cy = (((p.y - self.lo.y) / self.radius) as usize).min(self.ny - 1);
        let mut total = 0;
        for yy in cy.saturating_sub(1)..=(cy + 1).min(self.ny - 1) {
            let row = yy * self.nx;
            let (a, b) = (row + cx.saturating_sub(1), row + (cx + 1).min(self.nx - 1));
            total += self.cell_start[b + 1] - self.cell_start[a];
        }
        total
    }

    /// Calls `f(j)` for every particle `j != i` closer than the radius, cells visited
    /// row by row over the 3x3 block and particles in cell order.
    #[inline]
    fn visit(&self, positions: &[Vec2], i: usize, mut f: impl FnMut(u32)) {
        let p = positions[i];
        let r2 = self.radius * self.radius;
        let cx = (((p.x - self.lo.x) / self.radius) as usize).min(self.nx - 1);
        let cy = (((p.y - self.lo.y) / self.radius) as usize).min(self.ny - 1);
        for yy in cy.saturating_sub(1)..=(cy + 1).min(self.ny - 1) {
            for xx in cx.saturating_sub(1)..=(cx + 1).min(self.nx - 1) {
                let c = yy * self.nx + xx;
                let (s, e) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                for &j in &self.cell_particles[s..e] {
                    if j as usize != i && (positions[j as usize] - p).norm_squared() < r2 {
                        f(j);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(positions: &[Vec2], radius: f64, i: usize) -> Vec<u32> {
        (0..positions.len())
            .filter(|&j| j != i && (positions[j] - positions[i]).norm_squared() < radius * radius)
            .map(|j| j as u32)
            .collect()
    }

    proptest! {
        #[test]
        fn matches_brute_force(
            raw in prop::collection::vec((-1.0f64..1.0, -0.5f64..0.5), 1..300),
            radius in 0.01f64..0.4,
        ) {
            let positions: Vec<Vec2> = raw.iter().map(|&(x, y)| Vec2::new(x, y)).collect();
            let mut lists = NeighbourLists::new();
            lists.build(&positions, radius, |i| i % 7 != 3).unwrap();
            for i in 0..positions.len() {
                let mut got = lists.of(i).to_vec();
                got.sort_unstable();
                let want = if i % 7 == 3 { vec![] } else { brute(&positions, radius, i) };
                prop_assert_eq!(got, want);
            }
        }
    }

    #[test]
    fn order_does_not_depend_on_threads() {
        let positions: Vec<Vec2> = (0..5000)
            .map(|k| {
                let t = k as f64 * 0.618_033_988_75;
                Vec2::new(t.fract() * 2.0, (t * 0.37).fract())
            })
            .collect();
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut l = NeighbourLists::new();
                l.build(&positions, 0.05, |_| true).unwrap();
                (0..positions.len())
                    .map(|i| l.of(i).to_vec())
                    .collect::<Vec<_>>()
            })
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn non_finite_position_is_an_error_naming_the_particle() {
        let positions = vec![Vec2::new(0.0, 0.0), Vec2::new(f64::NAN, 0.0)];
        let err = NeighbourLists::new()
            .build(&positions, 0.1, |_| true)
            .unwrap_err();
        assert_eq!(err, NeighbourError::NonFinitePosition { particle: 1 });
    }

    #[test]
    fn runaway_particle_is_an_error() {
        let positions = vec![Vec2::new(0.0, 0.0), Vec2::new(1e3, 1e3)];
        let err = NeighbourLists::new()
            .build(&positions, 0.01, |_| true)
            .unwrap_err();
        assert!(matches!(err, NeighbourError::DomainTooLarge { .. }));
    }
}
