//! The live view's steps off the relay: the relay pushes each into a
//! wait-free SPSC ring ([`crate::jaka::spsc`]) and a forwarding thread (normal
//! scheduling) hands them to the viewer's channel. A std channel's send may
//! take the channel's waker lock when the receiver is parked in `recv`, a
//! lock the viewer's thread takes too; the ring keeps that lock off the relay.
//! A full ring, or a full viewer channel, drops steps: the relay never waits.

use core::time::Duration;
use std::sync::mpsc::{SyncSender, TrySendError};
use std::thread::JoinHandle;

use super::error::RunError;
use super::relay::LiveStep;
use crate::jaka::spsc;

/// Steps the ring holds (a second at 8 ms).
pub(crate) const LIVE_RING: usize = 128;

/// The relay's end of the live view.
pub(crate) type LiveTx = spsc::Producer<LiveStep, LIVE_RING>;

/// How often the forwarder looks at an empty ring.
const POLL: Duration = Duration::from_millis(2);

/// Starts the forwarder into `viewer`; it ends once the relay's end is
/// dropped and the ring is empty, or the viewer hung up.
pub(crate) fn start(viewer: SyncSender<LiveStep>) -> Result<(LiveTx, JoinHandle<()>), RunError> {
    let (tx, mut rx) = spsc::channel::<LiveStep, LIVE_RING>();
    let thread = std::thread::Builder::new()
        .name("live-view".into())
        .spawn(move || {
            loop {
                let dropped = rx.producer_dropped();
                while let Some(step) = rx.pop() {
                    if let Err(TrySendError::Disconnected(_)) = viewer.try_send(step) {
                        return;
                    }
                }
                if dropped {
                    return;
                }
                std::thread::sleep(POLL);
            }
        })
        .map_err(|e| RunError::RelayGone(format!("cannot start the live view's thread: {e}")))?;
    Ok((tx, thread))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use twinarm_shared::ipc::CoreState;
    use twinarm_shared::{GripperCommand, JointVector};

    fn step(n: u32) -> LiveStep {
        LiveStep {
            plan_id: 1,
            t_s: f64::from(n),
            setpoint: JointVector::ZERO,
            measured: JointVector::ZERO,
            state: CoreState::Running,
            points_done: n,
            points_total: 100,
            segment: 0,
            gripper: GripperCommand::Open,
            opening_m: None,
        }
    }

    #[test]
    fn steps_reach_the_viewer_in_order_and_the_forwarder_ends_with_the_relay() {
        let (viewer, steps) = std::sync::mpsc::sync_channel(1000);
        let (mut tx, thread) = start(viewer).unwrap();
        for n in 0..50 {
            // the ring may be full for a moment: a real relay drops the step, this one waits
            while tx.push(step(n)).is_err() {
                std::thread::sleep(POLL);
            }
        }
        drop(tx);
        thread.join().unwrap();
        let got: Vec<u32> = steps.try_iter().map(|s| s.points_done).collect();
        assert_eq!(got, (0..50).collect::<Vec<_>>());
    }
}
