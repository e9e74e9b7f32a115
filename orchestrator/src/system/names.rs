//! Variable names in a system description: `<instance>.<variable>` and `[*]` patterns.

use std::collections::BTreeMap;

use crate::model_description::{ModelDescription, ScalarVariable};

/// Splits `<instance>.<variable>` at the first dot.
pub fn split_name(s: &str) -> Option<(&str, &str)> {
    let (a, b) = s.split_once('.')?;
    if a.is_empty() || b.is_empty() {
        None
    } else {
        Some((a, b))
    }
}

/// Matches `name` against `pattern` where each `[*]` stands for `[<digits>]`; returns the
/// captured indices.
pub fn match_pattern(pattern: &str, name: &str) -> Option<Vec<u64>> {
    let parts: Vec<&str> = pattern.split("[*]").collect();
    let mut rest = name.strip_prefix(parts[0])?;
    let mut caps = Vec::new();
    for part in &parts[1..] {
        rest = rest.strip_prefix('[')?;
        let end = rest.find(']')?;
        let digits = &rest[..end];
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        caps.push(digits.parse().ok()?);
        rest = rest[end + 1..].strip_prefix(part)?;
    }
    if rest.is_empty() { Some(caps) } else { None }
}

pub(super) fn expand<'a>(
    md: &'a ModelDescription,
    pattern: &str,
) -> Vec<(Vec<u64>, &'a ScalarVariable)> {
    if !pattern.contains("[*]") {
        return md
            .variable(pattern)
            .map(|v| vec![(vec![], v)])
            .unwrap_or_default();
    }
    md.variables
        .iter()
        .filter_map(|v| match_pattern(pattern, &v.name).map(|c| (c, v)))
        .collect()
}

/// Which side of a connection an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The `from` variable.
    From,
    /// The `to` variable.
    To,
    /// The connection as a whole.
    Both,
}

/// Pairs the variables named by `fvar` in `from` with those named by `tvar` in `to`: one pair
/// for plain names, one per common index tuple for `[*]` patterns. Unequal index sets are an
/// error.
pub fn pair_variables<'a>(
    from: &'a ModelDescription,
    fvar: &str,
    to: &'a ModelDescription,
    tvar: &str,
) -> std::result::Result<Vec<(&'a ScalarVariable, &'a ScalarVariable)>, (Side, String)> {
    if fvar.contains("[*]") != tvar.contains("[*]") {
        return Err((
            Side::Both,
            "a pattern ([*]) must be on both sides or neither".into(),
        ));
    }
    let froms = expand(from, fvar);
    let tos = expand(to, tvar);
    if froms.is_empty() {
        return Err((Side::From, format!("has no variable matching {fvar:?}")));
    }
    if tos.is_empty() {
        return Err((Side::To, format!("has no variable matching {tvar:?}")));
    }
    let fmap: BTreeMap<Vec<u64>, &ScalarVariable> = froms.into_iter().collect();
    let tmap: BTreeMap<Vec<u64>, &ScalarVariable> = tos.into_iter().collect();
    let only_from: Vec<_> = fmap.keys().filter(|k| !tmap.contains_key(*k)).collect();
    let only_to: Vec<_> = tmap.keys().filter(|k| !fmap.contains_key(*k)).collect();
    if !only_from.is_empty() || !only_to.is_empty() {
        return Err((
            Side::Both,
            format!(
                "the index sets differ: {} indices only on the from side, {} only on the to side (first: {:?} / {:?})",
                only_from.len(),
                only_to.len(),
                only_from.first(),
                only_to.first()
            ),
        ));
    }
    Ok(fmap.iter().map(|(k, f)| (*f, tmap[k])).collect())
}
