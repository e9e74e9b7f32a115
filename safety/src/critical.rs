//! The critical wind speed: the smallest mean wind speed at which the first index exceeds its
//! limit, found by bisection between a safe and an unsafe speed (not read off a grid).

/// Result of a bisection.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Critical {
    /// Critical speed (midpoint of the last bracket), m/s; `None` when even `hi` is safe.
    pub speed: Option<f64>,
    /// The index that first exceeded its limit at the unsafe end of the final bracket.
    pub index: Option<String>,
    /// Final bracket (safe, unsafe), m/s.
    pub bracket: (f64, f64),
    /// Runs made.
    pub evaluations: usize,
    /// Where the critical speed lies relative to [lo, hi].
    pub status: Status,
}

/// Outcome of a critical-speed search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Status {
    /// Bracketed to the tolerance.
    Found,
    /// Already exceeded at `lo`: the critical speed is below the searched range.
    BelowRange,
    /// Not exceeded at `hi`: the critical speed is above the searched range.
    AboveRange,
    /// A run of the search failed without a usable history (an error, not a safety verdict);
    /// the reason is in `index`.
    Failed,
}

/// Bisects `exceeded(u)` — which returns the key of the first index over its limit at wind
/// speed `u`, or `None` when every index is within its limit — on [lo, hi] until the bracket is
/// narrower than `tol`. Assumes exceedance is monotone in `u` (it is for every index of the
/// paper's Fig. 17 over its range). An unsafe `lo` or a safe `hi` is reported in `status`, with
/// no speed.
pub fn bisect(
    mut exceeded: impl FnMut(f64) -> Result<Option<String>, String>,
    lo: f64,
    hi: f64,
    tol: f64,
) -> Result<Critical, String> {
    let mut n = 0;
    let mut check = |u: f64| {
        n += 1;
        exceeded(u)
    };
    if let Some(k) = check(lo)? {
        return Ok(Critical {
            speed: None,
            index: Some(k),
            bracket: (lo, lo),
            evaluations: n,
            status: Status::BelowRange,
        });
    }
    let Some(mut key) = check(hi)? else {
        return Ok(Critical {
            speed: None,
            index: None,
            bracket: (lo, hi),
            evaluations: n,
            status: Status::AboveRange,
        });
    };
    let (mut a, mut b) = (lo, hi);
    while b - a > tol {
        let m = 0.5 * (a + b);
        match check(m)? {
            Some(k) => {
                b = m;
                key = k;
            }
            None => a = m,
        }
    }
    Ok(Critical {
        speed: Some(0.5 * (a + b)),
        index: Some(key),
        bracket: (a, b),
        evaluations: n,
        status: Status::Found,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_known_threshold_to_tolerance() {
        // Index value = (u/19.8)², limit 1: critical at exactly 19.8 m/s.
        let r = bisect(
            |u| Ok(((u / 19.8f64).powi(2) > 1.0).then(|| "sperling_lateral".to_string())),
            5.0,
            30.0,
            0.01,
        )
        .unwrap();
        let u = r.speed.unwrap();
        assert!((u - 19.8).abs() <= 0.01, "{u}");
        assert!(r.bracket.0 <= 19.8 && 19.8 <= r.bracket.1);
        assert_eq!(r.index.as_deref(), Some("sperling_lateral"));
        assert!(r.evaluations <= 2 + 12);
    }

    #[test]
    fn safe_everywhere_and_unsafe_start() {
        let r = bisect(|_| Ok(None), 5.0, 30.0, 0.1).unwrap();
        assert_eq!((r.speed, r.status), (None, Status::AboveRange));
        let r = bisect(|_| Ok(Some("q".into())), 5.0, 30.0, 0.1).unwrap();
        assert_eq!((r.speed, r.status), (None, Status::BelowRange));
        assert_eq!(r.evaluations, 1);
    }
}
