//! The Jacobi preconditioner: `M = diag(A)`.

use super::krylov::Csr;
use super::{Precondition, PressureError};

/// The inverse diagonal.
#[derive(Debug, Default)]
pub(super) struct Jacobi {
    inv_diag: Vec<f64>,
}

impl Precondition for Jacobi {
    fn setup(&mut self, a: Csr) -> Result<(), PressureError> {
        self.inv_diag.clear();
        self.inv_diag
            .extend((0..a.n()).map(|i| 1.0 / a.diagonal(i)));
        Ok(())
    }

    fn apply(&mut self, _a: Csr<u32>, r: &[f64], z: &mut [f64]) {
        z.iter_mut()
            .zip(r)
            .zip(&self.inv_diag)
            .for_each(|((z, r), d)| *z = r * d);
    }
}
