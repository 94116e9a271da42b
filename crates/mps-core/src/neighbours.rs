//! Neighbour search: a cell-linked list with cell size equal to the largest interaction
//! radius, giving each particle the list of particles within that radius in O(N).
//!
//! Order is deterministic: particles are binned into cells by a stable counting sort in
//! index order, and each list visits the 3x3 block of cells in a fixed order. The lists
//! therefore do not depend on the number of threads that built them.

use crate::{pieces, Vec2};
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
    /// Each particle's cell as (column, row).
    cell_of: Vec<[u32; 2]>,
    /// `positions` in `cell_particles` order.
    cell_positions: Vec<Vec2>,
    /// Each target's neighbours before packing, in slots sized by its block of cells.
    scratch: Vec<u32>,
    /// Where each target's slot of `scratch` starts.
    starts: Vec<usize>,
    /// Each target's slot size, then its neighbour count.
    counts: Vec<u32>,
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
        if let Some(i) = positions
            .par_iter()
            .position_first(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(NeighbourError::NonFinitePosition { particle: i });
        }
        if n == 0 {
            self.offsets = vec![0];
            self.indices.clear();
            return Ok(());
        }
        // Minimum and maximum are exact, so the parallel reduction's grouping is immaterial.
        let (lo, hi) = positions
            .par_iter()
            .with_min_len(BLOCK)
            .fold(
                || (Vec2::repeat(f64::INFINITY), Vec2::repeat(f64::NEG_INFINITY)),
                |(lo, hi), p| (lo.inf(p), hi.sup(p)),
            )
            .reduce(
                || (Vec2::repeat(f64::INFINITY), Vec2::repeat(f64::NEG_INFINITY)),
                |a, b| (a.0.inf(&b.0), a.1.sup(&b.1)),
            );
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
        let cell = |p: &Vec2| -> [u32; 2] {
            let cx = (((p.x - lo.x) / radius) as usize).min(nx - 1);
            let cy = (((p.y - lo.y) / radius) as usize).min(ny - 1);
            [cx as u32, cy as u32]
        };
        let id = |[cx, cy]: [u32; 2]| cy as usize * nx + cx as usize;

        // Stable counting sort of particles into cells, and their positions in cell order
        // (so that the distance pass reads them contiguously).
        positions
            .par_iter()
            .with_min_len(BLOCK)
            .map(cell)
            .collect_into_vec(&mut self.cell_of);
        self.cell_start.clear();
        self.cell_start.resize(nx * ny + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[id(c) + 1] += 1;
        }
        for c in 0..nx * ny {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_particles.clear();
        self.cell_particles.resize(n, 0);
        {
            let mut fill = self.cell_start.clone();
            for (i, &c) in self.cell_of.iter().enumerate() {
                self.cell_particles[fill[id(c)] as usize] = i as u32;
                fill[id(c)] += 1;
            }
        }
        self.cell_particles
            .par_iter()
            .with_min_len(BLOCK)
            .map(|&j| positions[j as usize])
            .collect_into_vec(&mut self.cell_positions);

        let grid = Grid {
            radius,
            nx,
            ny,
            cell_start: &self.cell_start,
            cell_particles: &self.cell_particles,
            cell_positions: &self.cell_positions,
        };
        let cell_of = &self.cell_of;
        // One distance pass: each target's slot of a scratch array is sized by the
        // particles of its 3x3 block of cells (an upper bound, without distances), filled
        // in parallel by blocks of targets, then the found neighbours are packed into the
        // lists in the same order. (Counting first and filling second took two distance
        // passes.)
        let mut starts = std::mem::take(&mut self.starts);
        (0..n)
            .into_par_iter()
            .with_min_len(BLOCK)
            .map(|i| {
                if is_target(i) {
                    grid.block_size(cell_of[i])
                } else {
                    0
                }
            })
            .collect_into_vec(&mut self.counts);
        starts.clear();
        starts.reserve(n + 1);
        starts.push(0usize);
        for &b in &self.counts {
            let last = *starts.last().unwrap();
            starts.push(last + b as usize);
        }
        // Every slot is written before it is read: no need to clear what a previous build
        // left (zeroing it was a tenth of a build).
        self.scratch.resize(*starts.last().unwrap(), 0);
        pieces(&mut self.scratch, &starts, BLOCK)
            .into_par_iter()
            .zip(self.counts.par_chunks_mut(BLOCK))
            .for_each(|((first, out), counts)| {
                let base = starts[first];
                for (k, count) in counts.iter_mut().enumerate() {
                    if *count == 0 {
                        continue;
                    }
                    let i = first + k;
                    let slot = &mut out[starts[i] - base..starts[i + 1] - base];
                    *count = grid.fill(positions[i], cell_of[i], i as u32, slot) as u32;
                }
            });
        self.offsets.clear();
        self.offsets.reserve(n + 1);
        self.offsets.push(0);
        for &c in &self.counts {
            let last = *self.offsets.last().unwrap();
            self.offsets.push(last + c as usize);
        }
        self.indices.resize(*self.offsets.last().unwrap(), 0);
        let (offsets, scratch) = (&self.offsets, &self.scratch);
        pieces(&mut self.indices, offsets, BLOCK)
            .into_par_iter()
            .for_each(|(first, out)| {
                let base = offsets[first];
                for i in first..(first + BLOCK).min(n) {
                    let len = offsets[i + 1] - offsets[i];
                    out[offsets[i] - base..offsets[i + 1] - base]
                        .copy_from_slice(&scratch[starts[i]..starts[i] + len]);
                }
            });
        self.starts = starts;
        Ok(())
    }
}

/// Targets per parallel task of a build.
const BLOCK: usize = 1024;

/// The binned particles of one build.
struct Grid<'a> {
    radius: f64,
    nx: usize,
    ny: usize,
    cell_start: &'a [u32],
    cell_particles: &'a [u32],
    /// The particles' positions in `cell_particles` order.
    cell_positions: &'a [Vec2],
}

impl Grid<'_> {
    /// The rows of the 3x3 block of cells around cell `c` (column, row), each as the range of
    /// `cell_particles` its (up to) three consecutive cells occupy.
    #[inline]
    fn block_rows(&self, [cx, cy]: [u32; 2]) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        let (cx, cy) = (cx as usize, cy as usize);
        let (x0, x1) = (cx.saturating_sub(1), (cx + 1).min(self.nx - 1));
        (cy.saturating_sub(1)..=(cy + 1).min(self.ny - 1)).map(move |yy| {
            let row = yy * self.nx;
            self.cell_start[row + x0] as usize..self.cell_start[row + x1 + 1] as usize
        })
    }

    /// The number of particles in the 3x3 block of cells around cell `c` (including the
    /// target itself): an upper bound on its neighbours.
    #[inline]
    fn block_size(&self, c: [u32; 2]) -> u32 {
        self.block_rows(c).map(|r| r.len() as u32).sum()
    }

    /// Writes into `slot` every particle `j != i` closer than the radius to `p` (particle
    /// `i`, in cell `c`), cells visited row by row over the 3x3 block and particles in
    /// cell order, and returns how many. `slot` holds the block ([`Grid::block_size`]).
    /// Each candidate is written and kept or overwritten without a branch (about a third
    /// of the block is kept, an unpredictable branch).
    #[inline]
    fn fill(&self, p: Vec2, c: [u32; 2], i: u32, slot: &mut [u32]) -> usize {
        let r2 = self.radius * self.radius;
        let mut m = 0;
        for range in self.block_rows(c) {
            let js = &self.cell_particles[range.clone()];
            let qs = &self.cell_positions[range];
            for (&j, q) in js.iter().zip(qs) {
                // m <= the candidates seen before this one < slot.len().
                slot[m] = j;
                m += usize::from(j != i && (q - p).norm_squared() < r2);
            }
        }
        m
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

    /// The lists' order, which every sum over neighbours follows: ascending cell of the
    /// neighbour (cells of side `radius` from the particles' lower corner, row by row),
    /// then ascending index.
    fn expected_order(positions: &[Vec2], radius: f64, i: usize) -> Vec<u32> {
        let lo = positions
            .iter()
            .fold(Vec2::repeat(f64::INFINITY), |a, p| a.inf(p));
        let hi = positions
            .iter()
            .fold(Vec2::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
        let nx = ((hi.x - lo.x) / radius).floor() as usize + 1;
        let ny = ((hi.y - lo.y) / radius).floor() as usize + 1;
        let cell = |p: Vec2| {
            let cx = (((p.x - lo.x) / radius) as usize).min(nx - 1);
            let cy = (((p.y - lo.y) / radius) as usize).min(ny - 1);
            cy * nx + cx
        };
        let mut js = brute(positions, radius, i);
        js.sort_by_key(|&j| (cell(positions[j as usize]), j));
        js
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn lists_follow_cell_then_index_order(
            raw in prop::collection::vec((-1.0f64..1.0, -0.5f64..0.5), 1..1500),
            radius in 0.01f64..0.4,
        ) {
            let positions: Vec<Vec2> = raw.iter().map(|&(x, y)| Vec2::new(x, y)).collect();
            let mut lists = NeighbourLists::new();
            lists.build(&positions, radius, |i| i % 5 != 1).unwrap();
            for i in 0..positions.len() {
                let want = if i % 5 == 1 { vec![] } else { expected_order(&positions, radius, i) };
                prop_assert_eq!(lists.of(i), &want[..]);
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
            let pool = crate::test_pool(threads);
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
