//! The task subspace `S` (paper Sec. III-C.2): orthonormal columns that select and rotate the
//! directions a task acts in, `σ := Sᵀσ`, `A := SᵀA`, `γ := Sᵀγ`.

use nalgebra::{DMatrix, Rotation3};

/// A subspace basis: a `dim × m` matrix with orthonormal columns (`dim` = 6 for Cartesian tasks,
/// n for joint tasks).
#[derive(Debug, PartialEq)]
pub struct Subspace {
    matrix: DMatrix<f64>,
}

impl Clone for Subspace {
    fn clone(&self) -> Subspace {
        Subspace {
            matrix: self.matrix.clone(),
        }
    }

    /// Reuses the matrix when the shapes agree.
    fn clone_from(&mut self, s: &Subspace) {
        if self.matrix.shape() == s.matrix.shape() {
            self.matrix.copy_from(&s.matrix);
        } else {
            self.matrix = s.matrix.clone();
        }
    }
}

/// How far `SᵀS` may be from the identity.
const ORTHONORMAL_TOLERANCE: f64 = 1e-9;

impl Subspace {
    /// The whole space of dimension `dim`: `S = I`.
    pub fn full(dim: usize) -> Subspace {
        Subspace {
            matrix: DMatrix::identity(dim, dim),
        }
    }

    /// The unit vectors `e_r` for the listed rows of a `dim`-dimensional space.
    pub fn rows(dim: usize, rows: &[usize]) -> Result<Subspace, String> {
        let mut matrix = DMatrix::zeros(dim, rows.len());
        for (c, &r) in rows.iter().enumerate() {
            if r >= dim {
                return Err(format!(
                    "row {r} is outside the {dim}-dimensional task space"
                ));
            }
            matrix[(r, c)] = 1.0;
        }
        Subspace::explicit(matrix)
    }

    /// Cartesian axes of a task frame rotated by `rotation` from the base: axis indices 0–2 are
    /// the frame's x, y, z translations, 3–5 its x, y, z rotations. `S = diag(R, R) [e_a …]`.
    pub fn cartesian(rotation: &Rotation3<f64>, axes: &[usize]) -> Result<Subspace, String> {
        let mut matrix = DMatrix::zeros(6, axes.len());
        for (c, &a) in axes.iter().enumerate() {
            if a >= 6 {
                return Err(format!(
                    "Cartesian axis {a} does not exist (0–2 translation, 3–5 rotation)"
                ));
            }
            let column = rotation.matrix().column(a % 3);
            matrix.view_mut((3 * (a / 3), c), (3, 1)).copy_from(&column);
        }
        Subspace::explicit(matrix)
    }

    /// A given basis; its columns must be orthonormal.
    pub fn explicit(matrix: DMatrix<f64>) -> Result<Subspace, String> {
        if matrix.ncols() == 0 || matrix.ncols() > matrix.nrows() {
            return Err(format!(
                "S must have between 1 and {} columns, got {}",
                matrix.nrows(),
                matrix.ncols()
            ));
        }
        if matrix.iter().any(|v| !v.is_finite()) {
            return Err("S has entries that are not finite".into());
        }
        let gram = matrix.transpose() * &matrix;
        let err = (gram - DMatrix::identity(matrix.ncols(), matrix.ncols())).amax();
        if err > ORTHONORMAL_TOLERANCE {
            return Err(format!(
                "S must have orthonormal columns (|SᵀS − I| = {err:.3e})"
            ));
        }
        Ok(Subspace { matrix })
    }

    /// Dimension of the full task space (rows of `S`).
    pub fn full_dim(&self) -> usize {
        self.matrix.nrows()
    }

    /// Dimension `m` of the subspace (columns of `S`).
    pub fn dim(&self) -> usize {
        self.matrix.ncols()
    }

    /// The basis matrix.
    pub fn matrix(&self) -> &DMatrix<f64> {
        &self.matrix
    }
}
