//! The robot as it looks, for the page: the convex hull of each official
//! JAKA Zu3 link mesh (`assets/robot/zu3_link_hulls.json`, embedded in the
//! binary), checked once and served on `GET /api/robot/hulls` as
//! `{"source", "links": [{"name": "Link_k", "points_m": [x, y, z, ...]}]}`:
//! `Link_0` (base) to `Link_6` (flange) in that order, each link's hull
//! points in its own link frame, metres, flattened. The page builds each
//! link's mesh from its points (three's `ConvexGeometry`) and poses it by
//! its forward kinematics.

use serde_json::{Value, json};
use twinarm_shared::LINK_COUNT;

/// The shipped hulls, as the repository has them.
pub const HULLS_JSON: &str = include_str!("../../../assets/robot/zu3_link_hulls.json");

/// Where [`HULLS_JSON`] comes from, for the errors.
pub const HULLS_ASSET: &str = "assets/robot/zu3_link_hulls.json";

/// Fewest points a link's hull may have (a tetrahedron).
pub const MIN_POINTS: usize = 4;

/// Most points a link's hull may have (the shipped links have 576 to 1667).
pub const MAX_POINTS: usize = 4096;

/// Largest coordinate a hull point may have, metres (the Zu3's links are
/// under 0.3 m from their own frame's origin).
pub const MAX_COORD_M: f64 = 2.0;

/// What is wrong with a hulls file.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum HullsError {
    /// Not JSON.
    #[error("{asset}: not JSON: {reason}")]
    Json {
        /// The file.
        asset: &'static str,
        /// The parser's message.
        reason: String,
    },
    /// A field is missing or of the wrong kind.
    #[error("{asset}: {field} {problem}")]
    Field {
        /// The file.
        asset: &'static str,
        /// The field (`links.Link_3.hull_m[12]`, ...).
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}

fn field(asset: &'static str, field: impl Into<String>, problem: impl Into<String>) -> HullsError {
    HullsError::Field {
        asset,
        field: field.into(),
        problem: problem.into(),
    }
}

/// The page's form of the hulls file `text` (named `asset` in the errors):
/// every link `Link_0` .. `Link_6` present, each with [`MIN_POINTS`] to
/// [`MAX_POINTS`] points of three finite coordinates within
/// [`MAX_COORD_M`], and as many points as its `hull_points` says.
pub fn page_form(text: &str, asset: &'static str) -> Result<Value, HullsError> {
    let doc: Value = serde_json::from_str(text).map_err(|e| HullsError::Json {
        asset,
        reason: e.to_string(),
    })?;
    let source = doc
        .get("source")
        .and_then(Value::as_str)
        .ok_or_else(|| field(asset, "source", "is missing or not a string"))?;
    let links = doc
        .get("links")
        .and_then(Value::as_object)
        .ok_or_else(|| field(asset, "links", "is missing or not an object"))?;
    let mut out = Vec::with_capacity(LINK_COUNT);
    for k in 0..LINK_COUNT {
        let name = format!("Link_{k}");
        let link = links
            .get(&name)
            .ok_or_else(|| field(asset, format!("links.{name}"), "is missing"))?;
        let points = link
            .get("hull_m")
            .and_then(Value::as_array)
            .ok_or_else(|| field(asset, format!("links.{name}.hull_m"), "is missing or not an array"))?;
        if !(MIN_POINTS..=MAX_POINTS).contains(&points.len()) {
            return Err(field(
                asset,
                format!("links.{name}.hull_m"),
                format!("has {} points: {MIN_POINTS} to {MAX_POINTS} expected", points.len()),
            ));
        }
        if let Some(n) = link.get("hull_points").and_then(Value::as_u64)
            && usize::try_from(n).ok() != Some(points.len())
        {
            return Err(field(
                asset,
                format!("links.{name}.hull_m"),
                format!("has {} points, its hull_points says {n}", points.len()),
            ));
        }
        let mut flat = Vec::with_capacity(points.len() * 3);
        for (i, p) in points.iter().enumerate() {
            let at = || format!("links.{name}.hull_m[{i}]");
            let p = p
                .as_array()
                .filter(|p| p.len() == 3)
                .ok_or_else(|| field(asset, at(), "is not [x, y, z]"))?;
            for c in p {
                let v = c
                    .as_f64()
                    .filter(|v| v.is_finite() && v.abs() <= MAX_COORD_M)
                    .ok_or_else(|| {
                        field(
                            asset,
                            at(),
                            format!("has {c}: a number within ±{MAX_COORD_M} m expected"),
                        )
                    })?;
                flat.push(v);
            }
        }
        out.push(json!({"name": name, "points_m": flat}));
    }
    Ok(json!({"source": source, "links": out}))
}

/// The page's form of the shipped hulls, as the body of `/api/robot/hulls`.
pub fn shipped_body() -> Result<String, HullsError> {
    page_form(HULLS_JSON, HULLS_ASSET).map(|v| v.to_string())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn the_shipped_hulls_have_every_link_with_its_points() {
        let v: Value = serde_json::from_str(&shipped_body().unwrap()).unwrap();
        let doc: Value = serde_json::from_str(HULLS_JSON).unwrap();
        let links = v["links"].as_array().unwrap();
        assert_eq!(links.len(), LINK_COUNT);
        for (k, l) in links.iter().enumerate() {
            let name = format!("Link_{k}");
            assert_eq!(l["name"], name.as_str());
            let flat = l["points_m"].as_array().unwrap();
            let orig = doc["links"][&name]["hull_m"].as_array().unwrap();
            assert_eq!(flat.len(), orig.len() * 3, "{name}");
            // the same numbers in the same order
            for (i, p) in orig.iter().enumerate() {
                for c in 0..3 {
                    assert_eq!(flat[i * 3 + c].as_f64(), p[c].as_f64(), "{name} point {i}");
                }
            }
        }
        assert!(v["source"].as_str().unwrap().contains("Link_N.STL"));
    }

    fn doc_with(link3: &str) -> String {
        let mut links: Vec<String> = (0..LINK_COUNT)
            .map(|k| format!(r#""Link_{k}": {{"hull_m": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]]}}"#))
            .collect();
        links[3] = format!(r#""Link_3": {link3}"#);
        format!(r#"{{"source": "test", "links": {{{}}}}}"#, links.join(","))
    }

    #[test]
    fn a_bad_file_is_refused_naming_the_field_and_the_problem() {
        let ok = r#"{"hull_m": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]]}"#;
        assert!(page_form(&doc_with(ok), "t.json").is_ok());
        let cases = [
            (
                doc_with(r#"{"hull_m": [[0,0,0],[1,0,0],[0,1,0]]}"#),
                "links.Link_3.hull_m has 3 points",
            ),
            (
                doc_with(r#"{"hull_m": [[0,0,0],[1,0,0],[0,1,0],[0,0]]}"#),
                "links.Link_3.hull_m[3] is not [x, y, z]",
            ),
            (
                doc_with(r#"{"hull_m": [[0,0,0],[1,0,0],[0,1,0],[0,0,"a"]]}"#),
                "links.Link_3.hull_m[3] has \"a\"",
            ),
            (
                doc_with(r#"{"hull_m": [[0,0,0],[1,0,0],[0,1,0],[0,0,1e9]]}"#),
                "links.Link_3.hull_m[3] has 1000000000.0",
            ),
            (
                doc_with(r#"{"hull_points": 5, "hull_m": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]]}"#),
                "its hull_points says 5",
            ),
            (doc_with(r#"{"points": []}"#), "links.Link_3.hull_m is missing"),
            (doc_with(ok).replace("Link_6", "Link_7"), "links.Link_6 is missing"),
            (r#"{"links": {}}"#.to_string(), "source is missing"),
            ("{not json".to_string(), "not JSON"),
        ];
        for (text, want) in cases {
            let e = page_form(&text, "t.json").unwrap_err().to_string();
            assert!(e.starts_with("t.json: ") && e.contains(want), "{e:?} lacks {want:?}");
        }
        let many: Vec<String> = (0..=MAX_POINTS).map(|i| format!("[{},0,0]", i as f64 * 1e-4)).collect();
        let e = page_form(&doc_with(&format!(r#"{{"hull_m": [{}]}}"#, many.join(","))), "t.json").unwrap_err();
        assert!(e.to_string().contains("has 4097 points"), "{e}");
    }
}
