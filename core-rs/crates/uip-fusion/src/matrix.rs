//! A small fixed-size square matrix for the filters' covariances, and vectors.
//!
//! Hand-written rather than `nalgebra`: the filters only need products, transposes,
//! outer products and quadratic forms of one fixed size (both measurements are applied
//! as sequential scalar updates, so nothing is ever inverted), and ~150 lines here cost
//! far less build time than nalgebra's generic machinery on every target (wasm, PyO3).
//! glam stops at 4×4.

use glam::DVec3;

/// An N-vector.
pub(crate) type Vector<const N: usize> = [f64; N];

/// Row-major N×N matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mat<const N: usize>(pub [[f64; N]; N]);

impl<const N: usize> Mat<N> {
    /// All zeros.
    pub const ZERO: Mat<N> = Mat([[0.0; N]; N]);

    /// The identity (tests only).
    #[cfg(test)]
    #[must_use]
    pub(crate) fn identity() -> Self {
        Self::from_diagonal([1.0; N])
    }

    /// From row-major elements.
    #[must_use]
    pub fn from_rows(rows: [[f64; N]; N]) -> Self {
        Mat(rows)
    }

    /// Diagonal matrix.
    #[must_use]
    pub fn from_diagonal(d: Vector<N>) -> Self {
        let mut m = Self::ZERO;
        for (i, v) in d.into_iter().enumerate() {
            m.0[i][i] = v;
        }
        m
    }

    /// Element at `row`, `col`.
    ///
    /// # Panics
    /// If `row` or `col` is not below N (a programming error, not a data error).
    #[must_use]
    pub fn get(&self, row: usize, col: usize) -> f64 {
        self.0[row][col]
    }

    /// `self · other` (tests only: the dense reference for the structured products).
    #[cfg(test)]
    #[must_use]
    pub(crate) fn mul(&self, other: &Self) -> Self {
        let mut m = Self::ZERO;
        for i in 0..N {
            for j in 0..N {
                m.0[i][j] = (0..N).map(|k| self.0[i][k] * other.0[k][j]).sum();
            }
        }
        m
    }

    /// Transpose.
    #[must_use]
    pub fn transpose(&self) -> Self {
        let mut m = Self::ZERO;
        for i in 0..N {
            for j in 0..N {
                m.0[i][j] = self.0[j][i];
            }
        }
        m
    }

    /// `self + other`.
    #[must_use]
    pub fn add(&self, other: &Self) -> Self {
        let mut m = *self;
        for i in 0..N {
            for j in 0..N {
                m.0[i][j] += other.0[i][j];
            }
        }
        m
    }

    /// `self · v`.
    #[must_use]
    pub fn mul_vec(&self, v: &Vector<N>) -> Vector<N> {
        let mut out = [0.0; N];
        for (i, o) in out.iter_mut().enumerate() {
            *o = (0..N).map(|k| self.0[i][k] * v[k]).sum();
        }
        out
    }

    /// `vᵀ · self · v`.
    #[must_use]
    pub fn quadratic_form(&self, v: &Vector<N>) -> f64 {
        let mv = self.mul_vec(v);
        (0..N).map(|i| v[i] * mv[i]).sum()
    }

    /// `s · u · vᵀ`.
    #[must_use]
    pub fn outer(u: &Vector<N>, v: &Vector<N>, s: f64) -> Self {
        let mut m = Self::ZERO;
        for (row, ui) in m.0.iter_mut().zip(u) {
            for (e, vj) in row.iter_mut().zip(v) {
                *e = s * ui * vj;
            }
        }
        m
    }

    /// Writes the 3×3 block whose top-left element is (`row`, `col`) from three rows.
    ///
    /// # Panics
    /// If the block does not lie inside the matrix (`row` or `col` above N − 3).
    pub fn set_block(&mut self, row: usize, col: usize, rows: [DVec3; 3]) {
        for (i, r) in rows.iter().enumerate() {
            self.0[row + i][col..col + 3].copy_from_slice(&r.to_array());
        }
    }

    /// Averages with the transpose, removing rounding asymmetry (tests only).
    #[cfg(test)]
    #[must_use]
    pub(crate) fn symmetrized(&self) -> Self {
        let mut m = *self;
        for i in 0..N {
            for j in i + 1..N {
                let a = 0.5 * (self.0[i][j] + self.0[j][i]);
                m.0[i][j] = a;
                m.0[j][i] = a;
            }
        }
        m
    }

    /// Averages the matrix with its transpose in place and says whether it can be a
    /// covariance (finite, non-negative diagonal): the filters' per-step check in one pass
    /// (symmetry then holds by construction). On `false` the contents are unspecified;
    /// callers keep the matrix they had.
    #[must_use]
    pub fn symmetrize_covariance(&mut self) -> bool {
        let mut ok = true;
        for i in 0..N {
            ok &= self.0[i][i].is_finite() && self.0[i][i] >= 0.0;
            for j in i + 1..N {
                let a = 0.5 * (self.0[i][j] + self.0[j][i]);
                ok &= a.is_finite();
                self.0[i][j] = a;
                self.0[j][i] = a;
            }
        }
        ok
    }

    /// Joseph-form measurement update `P ← (I − k hᵀ) P (I − k hᵀ)ᵀ + r k kᵀ` of `P = self`,
    /// in place, by its rank-one structure: `M = P − k (hᵀP)`, then `M − (M h) kᵀ + r k kᵀ`,
    /// O(N²) instead of two dense O(N³) products (the hot path of every range update).
    /// Still the congruence plus a PSD term, so it keeps the Joseph form's robustness to
    /// rounding. `h` is given by its entries `(index, value)` in increasing index order:
    /// a range's row touches six of the body filter's 30 states, and the products with
    /// `h` then cost 6 N instead of N² (the zeros left out add nothing to the sums).
    pub fn joseph_update(&mut self, k: &Vector<N>, h: &[(usize, f64)], r: f64) {
        let mut ht_p = [0.0; N]; // hᵀ P, from P before the update
        for &(i, hi) in h {
            for (o, e) in ht_p.iter_mut().zip(&self.0[i]) {
                *o += hi * e;
            }
        }
        // Row by row: a row of M needs only hᵀP and P's same row, and the row's
        // (M h) only the row of M.
        for (row, ki) in self.0.iter_mut().zip(k) {
            for (e, c) in row.iter_mut().zip(&ht_p) {
                *e -= ki * c;
            }
            let mh: f64 = h.iter().map(|&(j, hj)| row[j] * hj).sum();
            for (e, kj) in row.iter_mut().zip(k) {
                *e += (r * ki - mh) * kj;
            }
        }
    }

    /// True when every element is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.0.iter().flatten().all(|v| v.is_finite())
    }

    /// True when finite and symmetric with a non-negative diagonal (necessary for a
    /// covariance; tests only, the filters use [`Mat::symmetrize_covariance`]).
    #[cfg(test)]
    #[must_use]
    pub(crate) fn looks_like_covariance(&self) -> bool {
        let symmetric = |i: usize, j: usize| {
            (self.0[i][j] - self.0[j][i]).abs() <= 1e-9 * (1.0 + self.0[i][i].abs() + self.0[j][j].abs())
        };
        self.is_finite() && (0..N).all(|i| self.0[i][i] >= 0.0) && (0..N).all(|i| (0..N).all(|j| symmetric(i, j)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Mat<6> {
        let mut m = Mat::<6>::ZERO;
        for i in 0..6 {
            for j in 0..6 {
                m.0[i][j] = (i * 6 + j) as f64 * 0.5 - 3.0;
            }
        }
        m
    }

    #[test]
    fn products_match_definitions() {
        let a = sample();
        assert_eq!(a.mul(&Mat::identity()), a);
        assert_eq!(Mat::identity().mul(&a), a);
        assert_eq!(a.transpose().transpose(), a);
        // (AB)ᵀ = BᵀAᵀ
        let b = a.add(&Mat::identity());
        assert_eq!(a.mul(&b).transpose(), b.transpose().mul(&a.transpose()));
        let v = [1.0, -2.0, 0.5, 3.0, 0.0, -1.0];
        let av = a.mul_vec(&v);
        let direct: f64 = (0..6).map(|i| v[i] * av[i]).sum();
        assert!((a.quadratic_form(&v) - direct).abs() < 1e-12);
        let o = Mat::outer(&v, &v, 2.0);
        assert_eq!(o.get(1, 3), 2.0 * -2.0 * 3.0);
        assert!(o.looks_like_covariance());
        assert!(!a.looks_like_covariance());
        assert!(a.symmetrized().symmetrized() == a.symmetrized());
        let mut asym = o;
        asym.0[1][3] += 0.25;
        assert!(asym.symmetrize_covariance());
        assert_eq!(asym, {
            let mut s = o;
            s.0[1][3] += 0.25;
            s.symmetrized()
        });
        let mut neg = o;
        neg.0[2][2] = -1.0;
        assert!(!neg.symmetrize_covariance());
        let mut nan = o;
        nan.0[1][4] = f64::NAN;
        assert!(!nan.symmetrize_covariance());
        let mut m = Mat::<9>::ZERO;
        m.set_block(6, 3, [DVec3::X, DVec3::Y, DVec3::Z]);
        assert_eq!((m.get(6, 3), m.get(7, 4), m.get(8, 5), m.get(6, 4)), (1.0, 1.0, 1.0, 0.0));
    }

    fn dense_entries<const N: usize>(h: &Vector<N>) -> [(usize, f64); N] {
        core::array::from_fn(|i| (i, h[i]))
    }

    #[test]
    fn joseph_update_equals_the_dense_products() {
        // A covariance (A Aᵀ + I) and a Kalman gain for a scalar measurement h.
        let a = sample();
        let p = a.mul(&a.transpose()).add(&Mat::identity());
        let h = [0.3, -0.8, 0.5, 0.0, 0.1, 0.0];
        let r = 0.04;
        let ph = p.mul_vec(&h);
        let s = p.quadratic_form(&h) + r;
        let k = ph.map(|v| v / s);
        let i_kh = Mat::identity().add(&Mat::outer(&k, &h, -1.0));
        let dense = i_kh.mul(&p).mul(&i_kh.transpose()).add(&Mat::outer(&k, &k, r));
        let mut fast = p;
        fast.joseph_update(&k, &dense_entries(&h), r);
        // Left out, the zeros of h change nothing, to the bit.
        let mut sparse = p;
        let nonzero: Vec<(usize, f64)> = h.iter().copied().enumerate().filter(|&(_, v)| v != 0.0).collect();
        sparse.joseph_update(&k, &nonzero, r);
        assert_eq!(sparse, fast);
        let scale = p.0.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..6 {
            for j in 0..6 {
                assert!((fast.0[i][j] - dense.0[i][j]).abs() < 1e-12 * scale, "({i}, {j}): {} vs {}", fast.0[i][j], dense.0[i][j]);
            }
        }
    }
}
