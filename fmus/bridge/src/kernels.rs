//! The bridge's two dense loops (the modal forces of the inputs, the deck outputs of the modal
//! state), compiled twice: for baseline x86-64 (two f64 per SSE2 instruction) and with AVX2
//! (four), chosen at run time, so the FMU still loads on any x86-64 machine. Without FMA the
//! AVX2 code performs the same IEEE multiplications and additions in the same order for every
//! element (the lanes are independent elements, never a reordered sum), so both give
//! bit-identical results; only the throughput differs.

/// Per row i: `f0 += x[i]·row` and `df += d[i]·row`, skipping zero factors.
#[inline(always)]
fn row_sums_body<'a>(
    rows: impl Iterator<Item = &'a Vec<f64>>,
    x: &[f64],
    d: &[f64],
    f0: &mut [f64],
    df: &mut [f64],
) {
    // One pass over each row for both sums (the rows are read from memory once).
    for ((row, &xi), &di) in rows.zip(x).zip(d) {
        match (xi != 0.0, di != 0.0) {
            (true, true) => {
                for ((f, g), r) in f0.iter_mut().zip(df.iter_mut()).zip(row) {
                    *f += xi * r;
                    *g += di * r;
                }
            }
            (true, false) => {
                for (f, r) in f0.iter_mut().zip(row) {
                    *f += xi * r;
                }
            }
            (false, true) => {
                for (g, r) in df.iter_mut().zip(row) {
                    *g += di * r;
                }
            }
            (false, false) => {}
        }
    }
}

/// Column k of the mode-major table `t` (`rows` entries each) times q[k] and v[k], summed over
/// k in order into `uq` and `uv`.
#[inline(always)]
fn column_sums_body(t: &[f64], rows: usize, q: &[f64], v: &[f64], uq: &mut [f64], uv: &mut [f64]) {
    for (k, col) in t.chunks_exact(rows).enumerate() {
        let (qk, vk) = (q[k], v[k]);
        for ((a, b), c) in uq.iter_mut().zip(uv.iter_mut()).zip(col) {
            *a += c * qk;
            *b += c * vk;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn row_sums_avx2<'a>(
    rows: impl Iterator<Item = &'a Vec<f64>>,
    x: &[f64],
    d: &[f64],
    f0: &mut [f64],
    df: &mut [f64],
) {
    row_sums_body(rows, x, d, f0, df)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn column_sums_avx2(t: &[f64], rows: usize, q: &[f64], v: &[f64], uq: &mut [f64], uv: &mut [f64]) {
    column_sums_body(t, rows, q, v, uq, uv)
}

/// See [`row_sums_body`].
pub fn row_sums<'a>(
    rows: impl Iterator<Item = &'a Vec<f64>>,
    x: &[f64],
    d: &[f64],
    f0: &mut [f64],
    df: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { row_sums_avx2(rows, x, d, f0, df) };
    }
    row_sums_body(rows, x, d, f0, df)
}

/// See [`column_sums_body`].
pub fn column_sums(t: &[f64], rows: usize, q: &[f64], v: &[f64], uq: &mut [f64], uv: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { column_sums_avx2(t, rows, q, v, uq, uv) };
    }
    column_sums_body(t, rows, q, v, uq, uv)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both builds of each loop give the same bits (on a machine without AVX2 the test compares
    /// the baseline with itself).
    #[test]
    fn avx2_and_baseline_sums_are_bit_identical() {
        let rows: Vec<Vec<f64>> = (0..37)
            .map(|i| {
                (0..23)
                    .map(|k| ((i * 31 + k * 17) as f64 * 0.37).sin())
                    .collect()
            })
            .collect();
        let x: Vec<f64> = (0..37)
            .map(|i| {
                if i % 5 == 0 {
                    0.0
                } else {
                    (i as f64).cos() * 1e5
                }
            })
            .collect();
        let d: Vec<f64> = (0..37)
            .map(|i| {
                if i % 3 == 0 {
                    0.0
                } else {
                    (i as f64 * 0.3).sin()
                }
            })
            .collect();
        let (mut a0, mut a1) = (vec![-0.0; 23], vec![-0.0; 23]);
        let (mut b0, mut b1) = (vec![-0.0; 23], vec![-0.0; 23]);
        row_sums_body(rows.iter(), &x, &d, &mut a0, &mut a1);
        row_sums(rows.iter(), &x, &d, &mut b0, &mut b1);
        assert_eq!(bits(&a0), bits(&b0));
        assert_eq!(bits(&a1), bits(&b1));
        let t: Vec<f64> = rows.concat();
        let (q, v) = (&x[..23], &d[..23]);
        let (mut u0, mut v0) = (vec![-0.0; 37], vec![-0.0; 37]);
        let (mut u1, mut v1) = (vec![-0.0; 37], vec![-0.0; 37]);
        column_sums_body(&t, 37, q, v, &mut u0, &mut v0);
        column_sums(&t, 37, q, v, &mut u1, &mut v1);
        assert_eq!(bits(&u0), bits(&u1));
        assert_eq!(bits(&v0), bits(&v1));
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }
}
