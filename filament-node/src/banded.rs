//! Banded linear systems: Gaussian elimination without pivoting for the penta-diagonal position
//! update and the tridiagonal tension equation. Both matrices are dominated by their diagonal
//! (the inertia term a/Δt² and the tension operator's -2|X_s|²), so no pivoting is needed.

/// A penta-diagonal matrix, row i holding the coefficients of x_{i-2} .. x_{i+2}.
#[derive(Debug, Clone, Default)]
pub struct Penta {
    pub rows: Vec<[f64; 5]>,
}

impl Penta {
    pub fn zeros(n: usize) -> Penta {
        Penta {
            rows: vec![[0.0; 5]; n],
        }
    }

    /// Factor in place (LU restricted to the band, no pivoting); the diagonal keeps the
    /// reciprocal of U's pivots. Solve with [`Penta::solve3`].
    pub fn factor(&mut self) {
        let rows = &mut self.rows[..];
        let n = rows.len();
        for k in 0..n {
            let inv = 1.0 / rows[k][2];
            let (u3, u4) = (rows[k][3], rows[k][4]);
            rows[k][2] = inv;
            if let Some(r) = rows.get_mut(k + 1) {
                let l = r[1] * inv;
                r[1] = l;
                r[2] -= l * u3;
                r[3] -= l * u4;
            }
            if let Some(r) = rows.get_mut(k + 2) {
                let l = r[0] * inv;
                r[0] = l;
                r[1] -= l * u3;
                r[2] -= l * u4;
            }
        }
    }

    /// Solve L U x = b in place for a factored matrix, for three right-hand sides at once (the
    /// x, y, z components). Entries of rows that reach outside the matrix are never read.
    pub fn solve3(&self, b: &mut [[f64; 3]]) {
        let n = self.rows.len();
        let (rows, b) = (&self.rows[..n], &mut b[..n]);
        if n == 0 {
            return;
        }
        // Forward: b_i -= l1 b_{i-1} + l0 b_{i-2}.
        if n > 1 {
            for c in 0..3 {
                b[1][c] -= rows[1][1] * b[0][c];
            }
        }
        for i in 2..n {
            let r = rows[i];
            let (p1, p2) = (b[i - 1], b[i - 2]);
            for c in 0..3 {
                b[i][c] -= r[1] * p1[c] + r[0] * p2[c];
            }
        }
        // Backward: x_i = (b_i - u3 x_{i+1} - u4 x_{i+2}) / u2.
        for c in 0..3 {
            b[n - 1][c] *= rows[n - 1][2];
        }
        if n > 1 {
            let r = rows[n - 2];
            for c in 0..3 {
                b[n - 2][c] = (b[n - 2][c] - r[3] * b[n - 1][c]) * r[2];
            }
        }
        for i in (0..n.saturating_sub(2)).rev() {
            let r = rows[i];
            let (q1, q2) = (b[i + 1], b[i + 2]);
            for c in 0..3 {
                b[i][c] = (b[i][c] - r[3] * q1[c] - r[4] * q2[c]) * r[2];
            }
        }
    }
}

/// Solve a tridiagonal system (Thomas): row i is `lower[i] x_{i-1} + diag[i] x_i + upper[i] x_{i+1}
/// = rhs[i]`; `rhs` becomes x, `upper` is used as scratch.
pub fn solve_tridiagonal(lower: &[f64], diag: &[f64], upper: &mut [f64], rhs: &mut [f64]) {
    let n = diag.len();
    let mut prev_c = 0.0;
    let mut prev_d = 0.0;
    for i in 0..n {
        let denom = diag[i] - lower[i] * prev_c;
        prev_c = upper[i] / denom;
        prev_d = (rhs[i] - lower[i] * prev_d) / denom;
        upper[i] = prev_c;
        rhs[i] = prev_d;
    }
    for i in (0..n.saturating_sub(1)).rev() {
        rhs[i] -= upper[i] * rhs[i + 1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn penta_solves_a_random_diagonally_dominant_system() {
        let n = 9;
        let mut m = Penta::zeros(n);
        let mut state = 7_u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for i in 0..n {
            for d in 0..5 {
                let j = i as isize + d as isize - 2;
                if (0..n as isize).contains(&j) {
                    m.rows[i][d] = if d == 2 { 5.0 + next() } else { next() };
                }
            }
        }
        let x: Vec<f64> = (0..n).map(|_| next()).collect();
        let b: Vec<f64> = (0..n)
            .map(|i| {
                (0..5)
                    .filter_map(|d| {
                        let j = i as isize + d as isize - 2;
                        (0..n as isize)
                            .contains(&j)
                            .then(|| m.rows[i][d] * x[j as usize])
                    })
                    .sum()
            })
            .collect();
        m.factor();
        // The three components carry b, 2b and -b: solutions x, 2x and -x.
        let mut b3: Vec<[f64; 3]> = b.iter().map(|&v| [v, 2.0 * v, -v]).collect();
        m.solve3(&mut b3);
        for (a, e) in b3.iter().zip(&x) {
            for (c, k) in [1.0, 2.0, -1.0].iter().enumerate() {
                assert!((a[c] - k * e).abs() < 2e-14, "{a:?} vs {e}");
            }
        }
    }

    #[test]
    fn thomas_solves_a_tridiagonal_system() {
        let lower = [0.0, 1.0, -0.5, 0.25];
        let diag = [4.0, 3.0, 5.0, 2.0];
        let mut upper = [1.0, -1.0, 0.5, 0.0];
        let x = [1.0, -2.0, 0.5, 3.0];
        let mut rhs: Vec<f64> = (0..4)
            .map(|i| {
                diag[i] * x[i]
                    + if i > 0 { lower[i] * x[i - 1] } else { 0.0 }
                    + if i < 3 { upper[i] * x[i + 1] } else { 0.0 }
            })
            .collect();
        solve_tridiagonal(&lower, &diag, &mut upper, &mut rhs);
        for (a, e) in rhs.iter().zip(&x) {
            assert!((a - e).abs() < 1e-14);
        }
    }
}
