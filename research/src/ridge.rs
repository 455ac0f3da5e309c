//! Ridge regression for the speed probes: least squares with an intercept
//! and an L2 penalty on the weights (not the intercept).

// Dense linear algebra reads clearer by index.
#![allow(clippy::needless_range_loop)]

/// Weights (the intercept last) fitting `y` from the rows of `x`, penalty `lam`.
pub fn ridge(x: &[Vec<f64>], y: &[f64], lam: f64) -> Vec<f64> {
    let d = x[0].len() + 1;
    let mut a = vec![vec![0.0; d + 1]; d];
    for (xi, yi) in x.iter().zip(y) {
        let mut r = xi.clone();
        r.push(1.0);
        for i in 0..d {
            for j in 0..d {
                a[i][j] += r[i] * r[j];
            }
            a[i][d] += r[i] * yi;
        }
    }
    for i in 0..d - 1 {
        a[i][i] += lam;
    }
    // Gauss-Jordan elimination with partial pivoting.
    for c in 0..d {
        let p = (c..d)
            .max_by(|&i, &j| a[i][c].abs().partial_cmp(&a[j][c].abs()).unwrap())
            .unwrap();
        a.swap(c, p);
        let piv = a[c][c];
        for j in c..=d {
            a[c][j] /= piv;
        }
        for i in 0..d {
            if i != c {
                let f = a[i][c];
                if f != 0.0 {
                    for j in c..=d {
                        a[i][j] -= f * a[c][j];
                    }
                }
            }
        }
    }
    (0..d).map(|i| a[i][d]).collect()
}

/// How well weights `w` fit: (R², root-mean-square error, s.d. of `y`).
pub fn fit(w: &[f64], x: &[Vec<f64>], y: &[f64]) -> (f64, f64, f64) {
    let m = y.iter().sum::<f64>() / y.len() as f64;
    let (mut ss, mut st) = (0.0, 0.0);
    for (xi, yi) in x.iter().zip(y) {
        let p: f64 = xi.iter().zip(w).map(|(a, b)| a * b).sum::<f64>() + w[w.len() - 1];
        ss += (yi - p).powi(2);
        st += (yi - m).powi(2);
    }
    let n = y.len() as f64;
    (1.0 - ss / st, (ss / n).sqrt(), (st / n).sqrt())
}
