//! Tests of the assembly and the solve.
/// The sequential transpose-and-merge that `symmetrize_into` replaced:
/// `(A + A^T) / 2` and the relative asymmetry, the reference its output must equal
/// bit for bit.
fn symmetrize_reference(
    row_ptr: &[usize],
    col: &[usize],
    val: &[f64],
) -> (Vec<usize>, Vec<usize>, Vec<f64>, f64) {
    let m = row_ptr.len() - 1;
    // The transpose, by counting sort on columns (rows come out sorted).
    let mut t_ptr = vec![0usize; m + 1];
    for &c in col {
        t_ptr[c + 1] += 1;
    }
    for r in 0..m {
        t_ptr[r + 1] += t_ptr[r];
    }
    let mut fill = t_ptr.clone();
    let mut t_col = vec![0usize; col.len()];
    let mut t_val = vec![0.0; col.len()];
    for r in 0..m {
        for p in row_ptr[r]..row_ptr[r + 1] {
            let c = col[p];
            t_col[fill[c]] = r;
            t_val[fill[c]] = val[p];
            fill[c] += 1;
        }
    }
    let mut out_ptr = Vec::with_capacity(m + 1);
    let mut out_col = Vec::with_capacity(col.len());
    let mut out_val = Vec::with_capacity(col.len());
    let (mut worst, mut diag_max) = (0.0f64, 0.0f64);
    out_ptr.push(0);
    for r in 0..m {
        let (mut a, mut b) = (row_ptr[r], t_ptr[r]);
        let (ae, be) = (row_ptr[r + 1], t_ptr[r + 1]);
        while a < ae || b < be {
            let (ca, cb) = (
                if a < ae { col[a] } else { usize::MAX },
                if b < be { t_col[b] } else { usize::MAX },
            );
            let (c, x, y) = match ca.cmp(&cb) {
                std::cmp::Ordering::Equal => {
                    a += 1;
                    b += 1;
                    (ca, val[a - 1], t_val[b - 1])
                }
                std::cmp::Ordering::Less => {
                    a += 1;
                    (ca, val[a - 1], 0.0)
                }
                std::cmp::Ordering::Greater => {
                    b += 1;
                    (cb, 0.0, t_val[b - 1])
                }
            };
            if c == r {
                diag_max = diag_max.max(x.abs());
            }
            worst = worst.max((x - y).abs());
            out_col.push(c);
            out_val.push(0.5 * (x + y));
        }
        out_ptr.push(out_col.len());
    }
    (
        out_ptr,
        out_col,
        out_val,
        if diag_max > 0.0 {
            worst / diag_max
        } else {
            0.0
        },
    )
}

use super::assembly::{symmetrize_ghosted_in_place, symmetrize_into, ROW_BLOCK};
use super::krylov::Csr;
use super::*;
use crate::geometry::fill_rectangle;
use crate::kernel::weight_sq;
use crate::kernel::LatticeConstants;
use crate::neighbours::NeighbourLists;
use crate::operators::Neighbourhood;
use crate::params::{CgImplementation, Preconditioner, PressureSolver, SingularClusterPolicy};
use crate::particles::ParticleKind;
use crate::particles::Particles;
use crate::walls::fixed_particle_wall;
use crate::Vec2;
use faer::sparse::SparseRowMat;

const L0: f64 = 0.01;

fn tank(width: f64, depth: f64) -> Particles {
    let mut p = Particles::new();
    p.extend(
        ParticleKind::Fluid,
        fill_rectangle(Vec2::zeros(), Vec2::new(width, depth), L0),
    );
    let wall = fixed_particle_wall(
        &[
            Vec2::new(0.0, depth + 0.05),
            Vec2::zeros(),
            Vec2::new(width, 0.0),
            Vec2::new(width, depth + 0.05),
        ],
        L0,
        4,
    );
    p.extend(ParticleKind::Wall, wall.wall);
    p.extend(ParticleKind::Dummy, wall.dummy);
    p
}

fn system(
    p: &Particles,
    dirichlet: &[bool],
    source: &[f64],
    policy: SingularClusterPolicy,
) -> Result<PressureSystem, PressureError> {
    let mut l = NeighbourLists::new();
    l.build(&p.position, 3.1 * L0, |i| p.kind[i] != ParticleKind::Dummy)
        .unwrap();
    let k = LatticeConstants::new(3.1, L0);
    let hood = Neighbourhood {
        position: &p.position,
        kind: &p.kind,
        lists: &l,
    };
    assemble(
        hood,
        GhostMap::default(),
        Equation {
            dirichlet,
            dirichlet_value: &[],
            source,
        },
        k,
        policy,
        &mut Workspace::default(),
    )
}

fn surface_flags(p: &Particles, depth: f64) -> Vec<bool> {
    p.position
        .iter()
        .zip(&p.kind)
        .map(|(x, k)| *k != ParticleKind::Dummy && x.y > depth - L0)
        .collect()
}

fn dense(m: &SparseRowMat<usize, f64>) -> faer::Mat<f64> {
    m.to_dense()
}

#[test]
fn matrix_is_symmetric_with_positive_diagonal() {
    let p = tank(0.1, 0.1);
    let src: Vec<f64> = (0..p.len()).map(|i| (i % 13) as f64 - 6.0).collect();
    let s = system(
        &p,
        &surface_flags(&p, 0.1),
        &src,
        SingularClusterPolicy::Error,
    )
    .unwrap();
    let a = dense(&s.matrix);
    for i in 0..a.nrows() {
        assert!(a[(i, i)] > 0.0);
        for j in 0..a.ncols() {
            assert_eq!(a[(i, j)], a[(j, i)]);
        }
    }
}

/// Fluid in a mirror-walled tank (optionally with a sloped right side), its ghosts
/// appended, and the pressure system with the top row as the free surface.
fn ghost_system(slope: bool) -> PressureSystem {
    use crate::walls::{make_ghosts, GhostRule, Ghosts, MirrorWall};
    let (w, h) = (0.12, 0.08);
    let line = if slope {
        vec![
            Vec2::new(0.0, 0.1),
            Vec2::zeros(),
            Vec2::new(0.06, 0.0),
            Vec2::new(0.16, 0.1),
        ]
    } else {
        vec![
            Vec2::new(0.0, 0.1),
            Vec2::zeros(),
            Vec2::new(w, 0.0),
            Vec2::new(w, 0.1),
        ]
    };
    let mut p = Particles::new();
    let fluid: Vec<Vec2> = fill_rectangle(Vec2::zeros(), Vec2::new(0.16, h), L0)
        .into_iter()
        .filter(|x| matches!(crate::geometry::signed_distance(&line, *x), Some(d) if d >= 0.5 * L0 - 1e-12))
        .collect();
    p.extend(ParticleKind::Fluid, fluid);
    let idx: Vec<u32> = (0..p.len() as u32).collect();
    let mut g = Ghosts::default();
    make_ghosts(
        &[MirrorWall::fixed(line)],
        &idx,
        &p.position,
        &p.velocity,
        &GhostRule {
            reach: 3.1 * L0,
            gravity: Vec2::new(0.0, -9.81),
            density: 1000.0,
            no_slip: true,
            scope: crate::params::NoSlipScope::Viscous,
        },
        &mut g,
    );
    let first = p.len();
    p.extend(ParticleKind::Ghost, g.position.iter().copied());
    let mut l = NeighbourLists::new();
    l.build(&p.position, 3.1 * L0, |i| p.kind[i].is_target())
        .unwrap();
    let k = LatticeConstants::new(3.1, L0);
    let hood = Neighbourhood {
        position: &p.position,
        kind: &p.kind,
        lists: &l,
    };
    let dirichlet: Vec<bool> = p
        .position
        .iter()
        .zip(&p.kind)
        .map(|(x, k)| *k == ParticleKind::Fluid && x.y > h - L0)
        .collect();
    let src = vec![0.0; p.len()];
    let map = GhostMap {
        first,
        source: &g.source,
        offset: &g.pressure_offset,
    };
    assemble(
        hood,
        map,
        Equation {
            dirichlet: &dirichlet,
            dirichlet_value: &[],
            source: &src,
        },
        k,
        SingularClusterPolicy::Error,
        &mut Workspace::default(),
    )
    .unwrap()
}

/// A xorshift generator (deterministic test data).
fn xorshift(mut state: u64) -> impl FnMut() -> u64 {
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    }
}

#[test]
fn in_place_symmetrisation_of_ghosted_rows_equals_the_merge_bit_for_bit() {
    // A symmetric matrix in which a few rows (ghosted) carry asymmetric entries; then
    // one ghosted entry without its transpose, which the in-place pass must refuse.
    let m = 2 * ROW_BLOCK + 31;
    let mut next = xorshift(0x2545_f491_4f6c_dd1du64);
    let mut rows: Vec<std::collections::BTreeMap<usize, f64>> = vec![Default::default(); m];
    let ghosted: Vec<bool> = (0..m).map(|r| r % 17 == 3 || r % 29 == 5).collect();
    for r in 0..m {
        rows[r].insert(r, 10.0 + (next() % 100) as f64 * 0.01);
        for _ in 0..5 {
            let c = (r + 1 + (next() % 40) as usize) % m;
            let x = -((next() % 1000) as f64) * 1e-3;
            rows[r].insert(c, x);
            let y = if ghosted[r] || ghosted[c] {
                x * (1.0 + 1e-3)
            } else {
                x
            };
            rows[c].insert(r, y);
        }
    }
    let csr = |rows: &[std::collections::BTreeMap<usize, f64>]| {
        let (mut ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
        for row in rows {
            col.extend(row.keys());
            val.extend(row.values());
            ptr.push(col.len());
        }
        (ptr, col, val)
    };
    let (ptr, col, val) = csr(&rows);
    let mut out = (Vec::new(), Vec::new(), Vec::new());
    let merged = symmetrize_into(&ptr, &col, &val, (&mut out.0, &mut out.1, &mut out.2));
    assert!(merged > 0.0);
    let mut in_place = val.clone();
    let a = symmetrize_ghosted_in_place(&ptr, &col, &mut in_place, &ghosted).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!((&out.0, &out.1), (&ptr, &col));
    assert_eq!(bits(&in_place), bits(&out.2));
    assert_eq!(a.to_bits(), merged.to_bits());
    // A ghost coupling cut on one side: refused, values untouched.
    let r = 3;
    let c = (r + 45) % m;
    rows[r].insert(c, -0.5);
    let (ptr, col, val) = csr(&rows);
    let mut v = val.clone();
    assert!(symmetrize_ghosted_in_place(&ptr, &col, &mut v, &ghosted).is_none());
    assert_eq!(bits(&v), bits(&val));
}

#[test]
fn parallel_symmetrisation_equals_the_sequential_merge_bit_for_bit() {
    // Rows with the diagonal and random off-diagonal columns: some pairs match, some
    // differ, some lack their transpose; over several row blocks.
    let m = 3 * ROW_BLOCK + 77;
    let mut next = xorshift(0x9e37_79b9_7f4a_7c15u64);
    let mut rows: Vec<std::collections::BTreeMap<usize, f64>> = vec![Default::default(); m];
    for r in 0..m {
        rows[r].insert(r, 10.0 + (next() % 100) as f64 * 0.01);
        for _ in 0..6 {
            let c = (r + 1 + (next() % 40) as usize) % m;
            let x = -((next() % 1000) as f64) * 1e-3;
            rows[r].insert(c, x);
            match next() % 4 {
                0 => {}
                1 => {
                    rows[c].insert(r, x * (1.0 + 1e-3));
                }
                _ => {
                    rows[c].insert(r, x);
                }
            }
        }
    }
    let (mut ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
    for row in &rows {
        col.extend(row.keys());
        val.extend(row.values());
        ptr.push(col.len());
    }
    let reference = symmetrize_reference(&ptr, &col, &val);
    assert!(reference.3 > 0.0);
    for threads in [1, 2] {
        let pool = crate::test_pool(threads);
        let mut out = (vec![7], vec![1, 2], vec![3.0]);
        let a = pool
            .install(|| symmetrize_into(&ptr, &col, &val, (&mut out.0, &mut out.1, &mut out.2)));
        assert_eq!(out.0, reference.0);
        assert_eq!(out.1, reference.1);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&out.2), bits(&reference.2));
        assert_eq!(a.to_bits(), reference.3.to_bits());
    }
}

#[test]
fn ghost_couplings_fold_into_a_symmetric_matrix() {
    // Right-angle corners: the reflections pair up exactly, nothing to average.
    let s = ghost_system(false);
    assert!(s.asymmetry < 1e-12, "asymmetry {}", s.asymmetry);
    // A 45 degree toe: a few couplings are cut on one side and averaged.
    let sloped = ghost_system(true);
    assert!(sloped.asymmetry < 0.1, "asymmetry {}", sloped.asymmetry);
    for sys in [&s, &sloped] {
        let a = sys.matrix.to_dense();
        for i in 0..a.nrows() {
            for j in 0..a.ncols() {
                assert_eq!(a[(i, j)], a[(j, i)]);
            }
        }
        // With hydrostatic ghost offsets and no source, the solution is the
        // hydrostatic field's discrete counterpart: positive and finite.
        let mut exact = vec![0.0; sys.row_of.len()];
        solve_direct(sys, &mut exact).unwrap();
        let params = PressureSolver {
            relative_tolerance: 1e-10,
            max_iterations: 2000,
            preconditioner: Preconditioner::IncompleteCholesky,
            singular_clusters: SingularClusterPolicy::Error,
            implementation: CgImplementation::Fused,
            amg_hierarchy_steps: 1,
        };
        let mut cg = vec![0.0; sys.row_of.len()];
        solve(sys, &params, &mut cg).unwrap();
        let scale = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(scale > 0.0);
        let err = exact
            .iter()
            .zip(&cg)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-6 * scale, "CG error {err} of {scale}");
    }
}

#[test]
fn row_assembly_equals_faer_triplet_assembly() {
    use faer::sparse::Triplet;
    let p = tank(0.1, 0.1);
    let src = vec![0.0; p.len()];
    let s = system(
        &p,
        &surface_flags(&p, 0.1),
        &src,
        SingularClusterPolicy::Error,
    )
    .unwrap();
    // Rebuild the same sums pair by pair as triplets (duplicates summed by faer).
    let mut l = NeighbourLists::new();
    l.build(&p.position, 3.1 * L0, |i| p.kind[i] != ParticleKind::Dummy)
        .unwrap();
    let k = LatticeConstants::new(3.1, L0);
    let coef = 4.0 / (k.lambda * k.number_density);
    let mut t = Vec::new();
    for (row, &i) in s.particle_of.iter().enumerate() {
        let i = i as usize;
        for &j in l.of(i) {
            let j = j as usize;
            let r2 = (p.position[j] - p.position[i]).norm_squared();
            if p.kind[j] == ParticleKind::Dummy || r2 >= k.radius * k.radius {
                continue;
            }
            let w = coef * weight_sq(r2, k.radius * k.radius);
            t.push(Triplet::new(row, row, w));
            if s.row_of[j] != NOT_UNKNOWN {
                t.push(Triplet::new(row, s.row_of[j] as usize, -w));
            }
        }
    }
    let m = s.particle_of.len();
    let reference = SparseRowMat::try_new_from_triplets(m, m, &t)
        .unwrap()
        .to_dense();
    let ours = s.matrix.to_dense();
    let err = (0..m)
        .flat_map(|i| (0..m).map(move |j| (i, j)))
        .fold(0.0f64, |e, (i, j)| {
            e.max((ours[(i, j)] - reference[(i, j)]).abs())
        });
    assert!(err < 1e-9 * ours[(0, 0)], "max difference {err}");
}

#[test]
fn conjugate_gradient_matches_sparse_cholesky() {
    let p = tank(0.2, 0.15);
    let src: Vec<f64> = p
        .position
        .iter()
        .map(|x| 1e4 * (x.x * 31.0).sin() + 5e3 * x.y)
        .collect();
    let s = system(
        &p,
        &surface_flags(&p, 0.15),
        &src,
        SingularClusterPolicy::Error,
    )
    .unwrap();
    let mut exact = vec![0.0; p.len()];
    solve_direct(&s, &mut exact).unwrap();
    let scale = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for preconditioner in [
        Preconditioner::Jacobi,
        Preconditioner::IncompleteCholesky,
        Preconditioner::Amg,
    ] {
        let mut iterations = Vec::new();
        for implementation in [CgImplementation::Fused, CgImplementation::Faer] {
            let params = PressureSolver {
                relative_tolerance: 1e-10,
                max_iterations: 2000,
                preconditioner,
                singular_clusters: SingularClusterPolicy::Error,
                implementation,
                amg_hierarchy_steps: 1,
            };
            let mut cg = vec![0.0; p.len()];
            let stats = solve(&s, &params, &mut cg).unwrap();
            assert!(stats.iterations > 0);
            assert!(stats.relative_residual <= 1e-10);
            iterations.push(stats.iterations);
            let err = exact
                .iter()
                .zip(&cg)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(
                err < 1e-7 * scale,
                "{preconditioner:?}, {implementation:?}: max error {err} of {scale}"
            );
        }
        // The same method: the loops differ only in rounding.
        assert!(
            iterations[0].abs_diff(iterations[1]) <= 1,
            "{preconditioner:?}: iterations {iterations:?}"
        );
    }
}

/// A tank of `width x depth` with the top row as free surface and a wavy source.
fn wavy_system(width: f64, depth: f64) -> PressureSystem {
    wavy_system_of(&tank(width, depth), depth)
}

/// The system of particles `p` with those above `surface - l0` as free surface and a wavy
/// source.
fn wavy_system_of(p: &Particles, surface: f64) -> PressureSystem {
    let src: Vec<f64> = p
        .position
        .iter()
        .map(|x| 1e4 * (x.x * 31.0).sin() + 5e3 * x.y)
        .collect();
    system(
        p,
        &surface_flags(p, surface),
        &src,
        SingularClusterPolicy::Error,
    )
    .unwrap()
}

fn xs(n: usize, seed: u64) -> Vec<f64> {
    let mut next = xorshift(seed);
    (0..n)
        .map(|_| (next() % 2001) as f64 / 1000.0 - 1.0)
        .collect()
}

#[test]
fn amg_coarsens_and_its_v_cycle_is_symmetric_positive_definite() {
    let s = wavy_system(0.6, 0.4);
    let a = Csr::of(&s.matrix);
    let n = a.n();
    let mut amg = amg::Amg::default();
    amg.setup(a).unwrap();
    let sizes = amg.sizes();
    assert!(sizes.len() >= 2, "levels {sizes:?}");
    assert_eq!(sizes[0], n);
    for w in sizes.windows(2) {
        assert!(2 * w[1] <= w[0], "levels {sizes:?}");
    }
    assert!(*sizes.last().unwrap() <= amg::COARSEST);
    // u . M^-1 v = v . M^-1 u, and v . M^-1 v > 0.
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
    let (u, v) = (xs(n, 3), xs(n, 7));
    let mut col32 = Vec::new();
    let a32 = a.with_columns(&mut col32);
    // The u32-column view gives the same products, bit for bit.
    let (mut au, mut au32) = (vec![0.0; n], vec![0.0; n]);
    a.mul(&u, &mut au);
    a32.mul(&u, &mut au32);
    assert_eq!(au, au32);
    let (mut mu, mut mv) = (vec![0.0; n], vec![0.0; n]);
    amg.apply(a32, &u, &mut mu);
    amg.apply(a32, &v, &mut mv);
    let (uv, vu) = (dot(&u, &mv), dot(&v, &mu));
    assert!(
        (uv - vu).abs() <= 1e-9 * dot(&u, &mu).abs().max(dot(&v, &mv).abs()),
        "{uv} vs {vu}"
    );
    assert!(dot(&u, &mu) > 0.0 && dot(&v, &mv) > 0.0);
    // Applying twice gives the same bits (no state leaks between applications).
    let mut again = vec![0.0; n];
    amg.apply(a32, &u, &mut again);
    assert_eq!(again, mu);
}

#[test]
fn amg_needs_fewer_iterations_than_ic0_and_does_not_depend_on_threads() {
    // About 10k unknowns: above the size at which the products run in parallel.
    let s = wavy_system(1.0, 1.0);
    let run = |preconditioner, threads| {
        let params = PressureSolver {
            relative_tolerance: 1e-8,
            max_iterations: 2000,
            preconditioner,
            singular_clusters: SingularClusterPolicy::Error,
            implementation: CgImplementation::Fused,
            amg_hierarchy_steps: 1,
        };
        let pool = crate::test_pool(threads);
        let mut x = vec![0.0; s.row_of.len()];
        let stats = pool.install(|| solve(&s, &params, &mut x)).unwrap();
        (stats.iterations, x)
    };
    let (amg_its, one) = run(Preconditioner::Amg, 1);
    let (_, two) = run(Preconditioner::Amg, 2);
    assert_eq!(one, two, "AMG solve differs between 1 and 2 threads");
    let (ic_its, _) = run(Preconditioner::IncompleteCholesky, 1);
    assert!(
        2 * amg_its <= ic_its,
        "AMG {amg_its} iterations against IC(0)'s {ic_its}"
    );
}

#[test]
fn cluster_without_free_surface_is_an_error_or_pinned() {
    let p = tank(0.1, 0.1);
    let src = vec![1.0; p.len()];
    let none = vec![false; p.len()];
    let err = system(&p, &none, &src, SingularClusterPolicy::Error).unwrap_err();
    match err {
        PressureError::SingularCluster {
            particles,
            first_particle,
            ..
        } => {
            assert_eq!(first_particle, 0);
            assert_eq!(particles, p.len() - p.count(ParticleKind::Dummy));
            assert!(err.to_string().contains("touches no free surface"));
        }
        other => panic!("unexpected {other:?}"),
    }
    let s = system(&p, &none, &src, SingularClusterPolicy::PinFirstParticle).unwrap();
    assert_eq!(s.pinned, 1);
    let mut x = vec![0.0; p.len()];
    solve_direct(&s, &mut x).unwrap();
    assert!(x.iter().all(|v| v.is_finite()));
    // As free surface only when small: this tank is water sealed in by walls.
    let unknowns = p.len() - p.count(ParticleKind::Dummy);
    let small = SingularClusterPolicy::FreeSurface {
        max_particles: unknowns - 1,
    };
    assert!(matches!(
        system(&p, &none, &src, small),
        Err(PressureError::SingularCluster { .. })
    ));
    let whole = SingularClusterPolicy::FreeSurface {
        max_particles: unknowns,
    };
    let s = system(&p, &none, &src, whole).unwrap();
    assert_eq!((s.released, s.pinned, s.matrix.nrows()), (unknowns, 0, 0));
}

#[test]
fn cg_that_cannot_converge_is_an_error() {
    let p = tank(0.2, 0.2);
    let src: Vec<f64> = p
        .position
        .iter()
        .map(|x| 1e4 * (x.x * 50.0).sin())
        .collect();
    let s = system(
        &p,
        &surface_flags(&p, 0.2),
        &src,
        SingularClusterPolicy::Error,
    )
    .unwrap();
    let params = PressureSolver {
        relative_tolerance: 1e-12,
        max_iterations: 3,
        preconditioner: Preconditioner::Jacobi,
        singular_clusters: SingularClusterPolicy::Error,
        implementation: CgImplementation::Fused,
        amg_hierarchy_steps: 1,
    };
    for implementation in [CgImplementation::Fused, CgImplementation::Faer] {
        let params = PressureSolver {
            implementation,
            ..params
        };
        let err = solve(&s, &params, &mut vec![0.0; p.len()]).unwrap_err();
        assert!(
            matches!(err, PressureError::NoConvergence { iterations: 3, .. }),
            "{err:?}"
        );
    }
}

#[test]
fn non_finite_source_names_the_particle() {
    let p = tank(0.1, 0.1);
    let mut src = vec![0.0; p.len()];
    src[5] = f64::NAN;
    let err = system(
        &p,
        &surface_flags(&p, 0.1),
        &src,
        SingularClusterPolicy::Error,
    )
    .unwrap_err();
    assert_eq!(err, PressureError::NonFiniteSource { particle: 5 });
}

/// The wavy tank with its fluid moved by a smooth displacement of `amplitude` (in l0)
/// and the particles below `surface` (a height) as the free surface's complement.
fn moved_system(amplitude: f64, surface: f64) -> PressureSystem {
    let (width, depth) = (0.6, 0.4);
    let mut p = tank(width, depth);
    for (x, k) in p.position.iter_mut().zip(&p.kind) {
        if *k == ParticleKind::Fluid {
            let d = amplitude * L0 * Vec2::new((x.y * 17.0).sin(), (x.x * 13.0).cos());
            *x += d;
        }
    }
    wavy_system_of(&p, surface)
}

fn amg_params(hierarchy_steps: usize) -> PressureSolver {
    PressureSolver {
        relative_tolerance: 1e-10,
        max_iterations: 2000,
        preconditioner: Preconditioner::Amg,
        singular_clusters: SingularClusterPolicy::Error,
        implementation: CgImplementation::Fused,
        amg_hierarchy_steps: hierarchy_steps,
    }
}

fn max_error(system: &PressureSystem, p: &[f64]) -> f64 {
    let mut exact = vec![0.0; p.len()];
    solve_direct(system, &mut exact).unwrap();
    let scale = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    exact
        .iter()
        .zip(p)
        .fold(0.0f64, |m, (e, v)| m.max((e - v).abs()))
        / scale
}

#[test]
fn a_reused_amg_hierarchy_solves_the_next_matrix_to_the_tolerance() {
    let first = moved_system(0.0, 0.4);
    let params = amg_params(10);
    let mut workspace = Workspace::default();
    let mut p = vec![0.0; first.row_of.len()];
    let stats = solve_step(&first, &params, &mut p, &mut workspace, false).unwrap();
    // Nothing to reuse yet: a setup.
    assert!(!stats.reused);
    // The next "step": particles moved by 0.05 l0 and the surface one row lower, so a row
    // of unknowns is gone; then one row higher again, so a row is new (no row in the
    // prolongation), then moved on.
    for (amplitude, surface, want_reuse) in
        [(0.05, 0.4 - L0, true), (0.1, 0.4, true), (0.15, 0.4, true)]
    {
        let next = moved_system(amplitude, surface);
        let mut p = vec![0.0; next.row_of.len()];
        let stats = solve_step(&next, &params, &mut p, &mut workspace, false).unwrap();
        assert_eq!(stats.reused, want_reuse, "{amplitude} {surface}");
        assert!(stats.relative_residual <= 1e-10);
        let fresh = solve_step(
            &next,
            &params,
            &mut vec![0.0; p.len()],
            &mut Workspace::default(),
            true,
        )
        .unwrap();
        assert!(!fresh.reused);
        assert!(
            stats.iterations <= 2 * fresh.iterations + 2,
            "reused {} its, fresh {}",
            stats.iterations,
            fresh.iterations
        );
        let err = max_error(&next, &p);
        assert!(err < 1e-7, "max error {err}");
    }
    // `fresh` and a hierarchy of one step set up whatever the workspace holds.
    let next = moved_system(0.2, 0.4);
    let mut p = vec![0.0; next.row_of.len()];
    assert!(
        !solve_step(&next, &params, &mut p, &mut workspace, true)
            .unwrap()
            .reused
    );
    assert!(
        !solve_step(&next, &amg_params(1), &mut p, &mut workspace, false)
            .unwrap()
            .reused
    );
}

#[test]
fn a_reuse_with_many_new_unknowns_sets_up_anew() {
    let params = amg_params(10);
    let mut workspace = Workspace::default();
    // A shallow surface first (few unknowns), then the whole depth: far more than a tenth
    // of the rows have no row in the prolongation.
    let shallow = moved_system(0.0, 0.2);
    solve_step(
        &shallow,
        &params,
        &mut vec![0.0; shallow.row_of.len()],
        &mut workspace,
        false,
    )
    .unwrap();
    let deep = moved_system(0.0, 0.4);
    let mut p = vec![0.0; deep.row_of.len()];
    let stats = solve_step(&deep, &params, &mut p, &mut workspace, false).unwrap();
    assert!(!stats.reused);
    assert!(max_error(&deep, &p) < 1e-7);
}
