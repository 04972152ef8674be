//! Dense kernels of the level solvers, on row-major slices with an explicit stride: dot
//! products (plain and in double-double precision), Householder reflectors, triangular solves
//! and a triangle's condition number. Small, allocation-free and independent of any solver.

// Index loops below mirror the matrix formulas they implement (rows, columns, strides).
#![allow(clippy::needless_range_loop)]

/// A sum kept as an unevaluated pair `hi + lo`, about twice the working precision (Dekker's
/// and Knuth's error-free transformations; Ogita, Rump & Oishi, "Accurate sum and dot product",
/// SIAM J. Sci. Comput. 2005).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct DoubleDouble {
    /// The leading part.
    pub(crate) hi: f64,
    /// What `hi` leaves of the exact sum.
    pub(crate) lo: f64,
}

impl DoubleDouble {
    /// Adds `x` exactly (Knuth's two-sum).
    pub(crate) fn add(&mut self, x: f64) {
        let s = self.hi + x;
        let b = s - self.hi;
        self.lo += (self.hi - (s - b)) + (x - b);
        self.hi = s;
    }

    /// Adds `a b` exactly (Dekker's product by splitting, no fused multiply-add needed).
    pub(crate) fn add_product(&mut self, a: f64, b: f64) {
        let p = a * b;
        let (ah, al) = split(a);
        let (bh, bl) = split(b);
        let e = ((ah * bh - p) + ah * bl + al * bh) + al * bl;
        self.add(p);
        self.lo += e;
    }

    pub(crate) fn value(self) -> f64 {
        self.hi + self.lo
    }
}

/// Dekker's split of `a` into two halves of 26 bits each (`a = hi + lo` exactly).
pub(crate) fn split(a: f64) -> (f64, f64) {
    let t = 134_217_729.0 * a;
    let hi = t - (t - a);
    (hi, a - hi)
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(crate) fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |a, x| a.max(x.abs()))
}

/// The Householder reflector `H = I − β v vᵀ` that zeroes column `col` of the `rows`-row matrix
/// `a` (row-major, `stride`) below its diagonal: `v` is written over the column from the diagonal
/// down; returns `(β, α)` with `H a_col = α e_col`. A zero column gives `β = 0, α = 0`.
pub(crate) fn reflector(a: &mut [f64], rows: usize, stride: usize, col: usize) -> (f64, f64) {
    let norm = (col..rows)
        .map(|i| a[i * stride + col] * a[i * stride + col])
        .sum::<f64>()
        .sqrt();
    if norm == 0.0 {
        return (0.0, 0.0);
    }
    let x0 = a[col * stride + col];
    let alpha = if x0 > 0.0 { -norm } else { norm };
    let v0 = x0 - alpha;
    a[col * stride + col] = v0;
    (1.0 / (norm * v0.abs()), alpha)
}

/// Applies reflector `col` (stored in `a`'s column `col`) to `a`'s column `other`.
pub(crate) fn reflect_column(
    a: &mut [f64],
    rows: usize,
    stride: usize,
    col: usize,
    beta: f64,
    other: usize,
) {
    let w: f64 = (col..rows)
        .map(|i| a[i * stride + col] * a[i * stride + other])
        .sum::<f64>()
        * beta;
    for i in col..rows {
        a[i * stride + other] -= w * a[i * stride + col];
    }
}

/// Applies reflector `col` (stored in `a`'s column `col`) to column `other` of `target`.
pub(crate) fn reflect_from(
    a: &[f64],
    target: &mut [f64],
    rows: usize,
    stride: usize,
    col: usize,
    beta: f64,
    other: usize,
) {
    let w: f64 = (col..rows)
        .map(|i| a[i * stride + col] * target[i * stride + other])
        .sum::<f64>()
        * beta;
    for i in col..rows {
        target[i * stride + other] -= w * a[i * stride + col];
    }
}

/// Overwrites `v[..k]` with `R⁻¹ v`, R the upper triangle of `r`'s first k rows.
pub(crate) fn solve_upper(r: &[f64], stride: usize, k: usize, v: &mut [f64]) {
    for i in (0..k).rev() {
        let mut x = v[i];
        for j in i + 1..k {
            x -= r[i * stride + j] * v[j];
        }
        v[i] = x / r[i * stride + i];
    }
}

/// Overwrites `v[..k]` with `R⁻ᵀ v`.
pub(crate) fn solve_upper_transposed(r: &[f64], stride: usize, k: usize, v: &mut [f64]) {
    for i in 0..k {
        let mut x = v[i];
        for j in 0..i {
            x -= r[j * stride + i] * v[j];
        }
        v[i] = x / r[i * stride + i];
    }
}

/// `|R|_F` of the upper triangle of `r`'s first k rows.
pub(crate) fn frobenius_upper(r: &[f64], stride: usize, k: usize) -> f64 {
    (0..k)
        .flat_map(|i| (i..k).map(move |j| (i, j)))
        .map(|(i, j)| r[i * stride + j] * r[i * stride + j])
        .sum::<f64>()
        .sqrt()
}

/// `|R|_F |R⁻¹|_F`, the inverse computed column by column into `inverse` (`column` scratch).
pub(crate) fn triangular_condition(
    r: &[f64],
    stride: usize,
    k: usize,
    inverse: &mut [f64],
    column: &mut [f64],
) -> f64 {
    let mut squares = 0.0;
    for col in 0..k {
        // Column `col` of R⁻¹ lives in rows 0..=col: the leading triangle's solve.
        column[..=col].fill(0.0);
        column[col] = 1.0;
        solve_upper(r, stride, col + 1, column);
        for i in 0..k {
            let v = if i <= col { column[i] } else { 0.0 };
            inverse[i * stride + col] = v;
            squares += v * v;
        }
    }
    frobenius_upper(r, stride, k) * squares.sqrt()
}
