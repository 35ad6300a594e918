//! The Node versions the page's npm packages accept: the `engines.node`
//! ranges of `ui/web/package-lock.json` (npm's range syntax, the forms the
//! lock uses: `^A.B.C`, `>=A`, `>= A.B.C`, `<A`, `A.B.C`, alternatives joined
//! by `||`, comparators within one joined by spaces).

use std::fmt;

/// A version `major.minor.patch`.
pub(crate) type Version = (u64, u64, u64);

/// Reads the leading `A.B.C` of a version string: `v20.20.2`,
/// `20.20.2-1nodesource1`, Debian's `18.20.4+dfsg-1~deb12u2` or `1:18.0.0`
/// (an epoch); missing parts count as 0 (`20` is 20.0.0).
pub(crate) fn parse_version(text: &str) -> Option<Version> {
    let s = text.trim();
    let s = s.split_once(':').map_or(s, |(_, rest)| rest);
    let s = s.strip_prefix('v').unwrap_or(s);
    let mut parts = [0u64; 3];
    let mut seen = 0;
    for (i, part) in s.split('.').take(3).enumerate() {
        let digits: String = part.chars().take_while(char::is_ascii_digit).collect();
        if digits.is_empty() {
            break;
        }
        parts[i] = digits.parse().ok()?;
        seen = i + 1;
        if digits.len() != part.len() {
            break;
        }
    }
    (seen > 0).then_some((parts[0], parts[1], parts[2]))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Op {
    AtLeast,
    Above,
    AtMost,
    Below,
    Exactly,
    Caret,
}

/// One `engines.node` range.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Range {
    text: String,
    /// Alternatives; each holds when all its comparators do.
    alternatives: Vec<Vec<(Op, Version)>>,
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

impl Range {
    /// Parses `text`; an error names the part that is not understood.
    pub(crate) fn parse(text: &str) -> Result<Self, String> {
        let mut alternatives = Vec::new();
        for alt in text.split("||") {
            // `>= 12.0.0`: the operator may stand apart from its version
            let mut tokens: Vec<String> = Vec::new();
            for word in alt.split_whitespace() {
                match tokens.last_mut() {
                    Some(last) if last.chars().all(|c| "<>=^".contains(c)) => last.push_str(word),
                    _ => tokens.push(word.to_owned()),
                }
            }
            if tokens.is_empty() {
                return Err(format!("node range {text:?}: an empty alternative"));
            }
            let mut all = Vec::new();
            for token in tokens {
                let (op, rest) = [
                    (">=", Op::AtLeast),
                    ("<=", Op::AtMost),
                    (">", Op::Above),
                    ("<", Op::Below),
                    ("^", Op::Caret),
                    ("=", Op::Exactly),
                ]
                .into_iter()
                .find_map(|(p, op)| token.strip_prefix(p).map(|rest| (op, rest)))
                .unwrap_or((Op::Exactly, token.as_str()));
                let v = parse_version(rest)
                    .filter(|_| rest.chars().all(|c| c.is_ascii_digit() || c == '.'))
                    .ok_or_else(|| format!("node range {text:?}: cannot read {token:?}"))?;
                all.push((op, v));
            }
            alternatives.push(all);
        }
        Ok(Self {
            text: text.trim().to_owned(),
            alternatives,
        })
    }

    /// Whether `v` is in the range.
    pub(crate) fn contains(&self, v: Version) -> bool {
        self.alternatives
            .iter()
            .any(|all| all.iter().all(|&(op, bound)| holds(op, bound, v)))
    }
}

fn holds(op: Op, bound: Version, v: Version) -> bool {
    match op {
        Op::AtLeast => v >= bound,
        Op::Above => v > bound,
        Op::AtMost => v <= bound,
        Op::Below => v < bound,
        Op::Exactly => v == bound,
        // ^A.B.C: the same leftmost non-zero part, not below A.B.C
        Op::Caret => {
            let upper = match bound {
                (0, 0, p) => (0, 0, p + 1),
                (0, m, _) => (0, m + 1, 0),
                (a, _, _) => (a + 1, 0, 0),
            };
            v >= bound && v < upper
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_read_as_node_and_debian_print_them() {
        assert_eq!(parse_version("v20.20.2"), Some((20, 20, 2)));
        assert_eq!(parse_version("20.20.2-1nodesource1+repack1"), Some((20, 20, 2)));
        assert_eq!(parse_version("18.20.4+dfsg-1~deb12u2"), Some((18, 20, 4)));
        assert_eq!(parse_version("1:18.0.0"), Some((18, 0, 0)));
        assert_eq!(parse_version("20"), Some((20, 0, 0)));
        assert_eq!(parse_version("13.7"), Some((13, 7, 0)));
        assert_eq!(parse_version("(none)"), None);
        assert_eq!(parse_version(""), None);
    }

    #[test]
    fn vites_range_takes_20_19_and_22_12_on_but_not_21_or_18() {
        let r = Range::parse("^20.19.0 || >=22.12.0").unwrap();
        assert!(r.contains((20, 19, 0)));
        assert!(r.contains((20, 20, 2)));
        assert!(!r.contains((20, 18, 9)));
        assert!(!r.contains((21, 0, 0)));
        assert!(!r.contains((22, 11, 0)));
        assert!(r.contains((22, 12, 0)));
        assert!(r.contains((24, 1, 0)));
        assert!(!r.contains((18, 20, 4)));
    }

    #[test]
    fn the_other_forms_of_the_lock_parse() {
        let r = Range::parse(">= 12.0.0").unwrap();
        assert!(r.contains((12, 0, 0)) && !r.contains((11, 9, 9)));
        let r = Range::parse("^10 || ^12 || ^13.7 || ^14 || >=15.0.1").unwrap();
        assert!(r.contains((13, 8, 0)) && !r.contains((13, 6, 0)) && !r.contains((11, 0, 0)));
        assert!(r.contains((20, 0, 0)) && !r.contains((15, 0, 0)));
        let r = Range::parse(">=20 <21").unwrap();
        assert!(r.contains((20, 5, 0)) && !r.contains((21, 0, 0)));
        assert!(Range::parse("^0.2.3").unwrap().contains((0, 2, 9)));
        assert!(!Range::parse("^0.2.3").unwrap().contains((0, 3, 0)));
    }

    #[test]
    fn a_range_it_cannot_read_is_an_error_naming_it() {
        let e = Range::parse("~20.1 || lts").unwrap_err();
        assert!(e.contains("~20.1"), "{e}");
        assert!(Range::parse("").is_err());
        assert!(Range::parse(">=20 ||").is_err());
    }
}
