//! What a policy file must be before tract sees it: a graph with nodes, and
//! initializers of the types twinarm writes (float, int8) whose data is as
//! long as their dims say and whose floats are finite. tract has panicked on
//! files outside this (a STRING initializer with raw data, a graph with no
//! nodes), so they never reach it; [`guarded`] catches what still would.

use core::cell::Cell;
use core::panic::AssertUnwindSafe;
use std::panic;
use std::sync::Once;

use tract_onnx::pb::{ModelProto, TensorProto, tensor_proto::DataType};

/// Most elements one initializer may declare (the shipped policies have under 40 000).
const MAX_INITIALIZER_ELEMENTS: i64 = 1 << 24;

/// Checks the graph and every initializer; `Err` is one line.
pub(crate) fn check(model: &ModelProto) -> Result<(), String> {
    let graph = model.graph.as_ref().ok_or_else(|| "no graph".to_string())?;
    if graph.node.is_empty() {
        return Err("the graph has no nodes".to_string());
    }
    graph.initializer.iter().try_for_each(initializer)
}

fn initializer(t: &TensorProto) -> Result<(), String> {
    let name = &t.name;
    let mut elements: i64 = 1;
    for &d in &t.dims {
        if d < 0 {
            return Err(format!("initializer `{name}` has a negative dimension {d}"));
        }
        elements = elements.saturating_mul(d);
    }
    if elements > MAX_INITIALIZER_ELEMENTS {
        return Err(format!(
            "initializer `{name}` declares {elements} elements, more than {MAX_INITIALIZER_ELEMENTS}"
        ));
    }
    let n = elements as usize;
    let (size, stored) = if t.data_type == DataType::Float as i32 {
        (4, t.float_data.len())
    } else if t.data_type == DataType::Int8 as i32 {
        (1, t.int32_data.len())
    } else {
        return Err(format!(
            "initializer `{name}` has element type {}, a policy file holds only float and int8",
            t.data_type
        ));
    };
    let held = if t.raw_data.is_empty() {
        stored
    } else {
        t.raw_data.len() / size
    };
    if held != n || (!t.raw_data.is_empty() && (stored != 0 || !t.raw_data.len().is_multiple_of(size))) {
        return Err(format!(
            "initializer `{name}` holds {held} values in {} raw bytes, its dims {:?} say {n}",
            t.raw_data.len(),
            t.dims
        ));
    }
    if t.data_type == DataType::Float as i32 {
        let finite = if t.raw_data.is_empty() {
            t.float_data.iter().all(|v| v.is_finite())
        } else {
            t.raw_data
                .chunks_exact(4)
                .all(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
        };
        if !finite {
            return Err(format!("initializer `{name}` holds a NaN or infinite value"));
        }
    }
    Ok(())
}

thread_local! {
    /// Set while [`guarded`] runs: the panic hook keeps quiet on this thread.
    static GUARDED: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` (a call into a library), turning a panic into `Err` with its
/// message instead of unwinding through the caller; the panic hook prints
/// nothing for it (the caller reports the refusal in one line).
pub(crate) fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    static QUIET_HOOK: Once = Once::new();
    QUIET_HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !GUARDED.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was = GUARDED.with(|g| g.replace(true));
    let result = panic::catch_unwind(AssertUnwindSafe(f));
    GUARDED.with(|g| g.set(was));
    result.map_err(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no message".to_string());
        format!(
            "the ONNX library panicked on it ({})",
            crate::robot_file::one_line(&message)
        )
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]

    use super::*;

    #[test]
    fn a_panic_inside_is_an_error_with_its_message() {
        let e = guarded(|| -> u32 { panic!("boom at 3") }).unwrap_err();
        assert_eq!(e, "the ONNX library panicked on it (boom at 3)");
        assert_eq!(guarded(|| 7).unwrap(), 7);
        assert!(!GUARDED.with(Cell::get));
    }
}
