//! Exact array lengths in TOML files. The span-aware TOML deserializer fills
//! a fixed-size array from the first elements and drops the rest, so a file
//! with 7 joints or a 4-element `xyz_m` would be taken. After the typed parse
//! succeeds, [`exact_lengths`] deserializes the same document once more from
//! a [`toml::Value`], whose arrays must be used up, and names the field whose
//! array is too long with the length it holds. Generic over the file's type:
//! no count is written here.

use serde::de::DeserializeOwned;
use serde_path_to_error::Segment;
use toml::Value;

/// At most this many shorter lengths are tried to find the one a field holds.
const MAX_LENGTH_TRIES: usize = 256;

/// Checks that every array in TOML `text` is as long as its field in `T`:
/// `Err` is one line naming the field and both lengths, e.g. "`joints` has 7
/// elements, the field holds 6". Call it after `toml::from_str::<T>` succeeded.
pub(crate) fn exact_lengths<T: DeserializeOwned>(text: &str) -> Result<(), String> {
    let Ok(table) = toml::from_str::<toml::Table>(text) else {
        // not a document: the typed parse reports it
        return Ok(());
    };
    let mut doc = Value::Table(table);
    let Err(e) = serde_path_to_error::deserialize::<_, T>(doc.clone()) else {
        return Ok(());
    };
    let path: Vec<Segment> = e.path().iter().cloned().collect();
    let field = e.path().to_string();
    let message = crate::robot_file::one_line(e.inner().message());
    let Some(got) = array_at(&mut doc, &path).map(|a| a.len()) else {
        return Err(format!("`{field}`: {message}"));
    };
    for keep in (0..got).rev().take(MAX_LENGTH_TRIES) {
        if let Some(a) = array_at(&mut doc, &path) {
            a.truncate(keep);
        }
        match serde_path_to_error::deserialize::<_, T>(doc.clone()) {
            Err(e) if e.path().to_string() == field => {}
            _ => return Err(format!("`{field}` has {got} elements, the field holds {keep}")),
        }
    }
    Err(format!(
        "`{field}` has {got} elements, more than the field holds ({message})"
    ))
}

fn array_at<'a>(doc: &'a mut Value, path: &[Segment]) -> Option<&'a mut Vec<Value>> {
    let mut v = doc;
    for s in path {
        v = match s {
            Segment::Seq { index } => v.as_array_mut()?.get_mut(*index)?,
            Segment::Map { key } => v.as_table_mut()?.get_mut(key)?,
            Segment::Enum { .. } | Segment::Unknown => return None,
        };
    }
    v.as_array_mut()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[derive(serde::Deserialize, Debug)]
    #[allow(dead_code)]
    struct Inner {
        xyz_m: [f32; 3],
    }

    #[derive(serde::Deserialize, Debug)]
    #[allow(dead_code)]
    struct Doc {
        joints: [f32; 6],
        pairs: [[f32; 2]; 2],
        free: Vec<f32>,
        inner: Vec<Inner>,
    }

    const GOOD: &str = "joints = [1, 2, 3, 4, 5, 6]\npairs = [[1, 2], [3, 4]]\nfree = [1, 2, 3, 4, 5, 6, 7, 8]\n[[inner]]\nxyz_m = [0, 0, 0]\n";

    #[test]
    fn exact_arrays_and_free_vectors_pass() {
        toml::from_str::<Doc>(GOOD).unwrap();
        exact_lengths::<Doc>(GOOD).unwrap();
    }

    #[test]
    fn an_array_longer_than_its_field_is_named_with_both_lengths() {
        for (from, to, says) in [
            (
                "joints = [1, 2, 3, 4, 5, 6]",
                "joints = [1, 2, 3, 4, 5, 6, 7]",
                "`joints` has 7 elements, the field holds 6",
            ),
            (
                "pairs = [[1, 2], [3, 4]]",
                "pairs = [[1, 2], [3, 4], [5, 6]]",
                "`pairs` has 3 elements, the field holds 2",
            ),
            (
                "pairs = [[1, 2], [3, 4]]",
                "pairs = [[1, 2, 9], [3, 4]]",
                "`pairs[0]` has 3 elements, the field holds 2",
            ),
            (
                "xyz_m = [0, 0, 0]",
                "xyz_m = [0, 0, 0, 0]",
                "`inner[0].xyz_m` has 4 elements, the field holds 3",
            ),
        ] {
            let text = GOOD.replace(from, to);
            // the span-aware parse drops the extras: this is what the check is for
            toml::from_str::<Doc>(&text).unwrap();
            let e = exact_lengths::<Doc>(&text).unwrap_err();
            assert_eq!(e, says, "{to}");
        }
    }
}
