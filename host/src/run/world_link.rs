//! The emulated cell's world across processes (`twinarm sim-cell` serves
//! it, `twinarm run --world tcp://HOST:PORT` uses it): one JSON object a
//! line each way on a loopback TCP port, one client at a time.
//!
//! Requests: `{"op":"before","group":G,"ids":[...]}` (before a motion of
//! group G: a new group's true scene into the world, the cubes not in `ids`
//! out of it), `{"op":"after","group":G,"cube":C}` (task C done: what the
//! world saw, measured by the rear camera). Answers: `{"ok":true}`,
//! `{"ok":true,"world":{...}}` or `{"ok":false,"error":"..."}`. A line over
//! [`MAX_LINE`] bytes or one that is not a request gets an error answer.

use core::net::SocketAddr;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::thread::JoinHandle;

use serde::Deserialize;
use serde_json::{Value, json};

use super::world_tasks::WorldTasks;
use crate::cell_world::TaskWorld;

/// Longest line either side reads, bytes.
pub const MAX_LINE: usize = 64 * 1024;
/// How long the client waits for an answer (a camera measurement included:
/// the image's rendering and reading take seconds in a debug build on a busy machine).
const ANSWER_TIMEOUT: Duration = Duration::from_secs(300);

#[derive(Debug, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
enum WorldRequest {
    Before { group: u64, ids: Vec<u8> },
    After { group: u64, cube: u8 },
}

/// Reads one line of at most [`MAX_LINE`] bytes (`None`: the peer closed).
fn read_line(reader: &mut impl BufRead) -> io::Result<Option<String>> {
    let mut buf = Vec::new();
    read_line_into(reader, &mut buf)
}

/// As [`read_line`], into `buf`, which keeps what has arrived of a line
/// across a read timeout (the next call goes on with it); emptied when a
/// line, an error or the end is returned.
fn read_line_into(reader: &mut impl BufRead, buf: &mut Vec<u8>) -> io::Result<Option<String>> {
    let room = (MAX_LINE as u64 + 1).saturating_sub(buf.len() as u64);
    let n = reader.take(room).read_until(b'\n', buf)?;
    if n == 0 && buf.is_empty() {
        return Ok(None);
    }
    let line = core::mem::take(buf);
    if line.last() != Some(&b'\n') {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("a line of more than {MAX_LINE} bytes, or cut short"),
        ));
    }
    String::from_utf8(line)
        .map(Some)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "a line that is not UTF-8"))
}

/// Closes a connection whose input cannot be framed any more: the write side
/// first (the peer reads the error answer, then the end), then what the peer
/// still sends is read and dropped, at most [`MAX_LINE`] bytes or one second,
/// so that closing does not reset the connection under the unread answer.
fn close_after_error(reader: &mut BufReader<TcpStream>) {
    let _ = reader.get_ref().shutdown(std::net::Shutdown::Write);
    let t0 = std::time::Instant::now();
    let mut dropped = 0_usize;
    let mut chunk = [0_u8; 4096];
    while dropped < MAX_LINE && t0.elapsed() < Duration::from_secs(1) {
        match reader.read(&mut chunk) {
            Ok(0) => return,
            Ok(n) => dropped += n,
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {}
            Err(_) => return,
        }
    }
}

/// The answer to one request line.
fn answer(tasks: &mut WorldTasks, line: &str) -> Value {
    match serde_json::from_str::<WorldRequest>(line) {
        Ok(WorldRequest::Before { group, ids }) => match tasks.before_ids(group, &ids) {
            Ok(()) => json!({ "ok": true }),
            Err(e) => json!({ "ok": false, "error": format!("group {group}: {e}") }),
        },
        Ok(WorldRequest::After { group, cube }) => match tasks.after(group, cube) {
            Ok(world) => json!({ "ok": true, "world": world }),
            Err(e) => json!({ "ok": false, "error": e }),
        },
        Err(e) => json!({ "ok": false, "error": format!("not a world request: {e}") }),
    }
}

/// A running world server; dropping it stops it.
#[derive(Debug)]
pub struct WorldServer {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl WorldServer {
    /// Serves `tasks` on 127.0.0.1:`port` (0: any free port).
    pub fn spawn(mut tasks: WorldTasks, port: u16) -> io::Result<Self> {
        let listener = TcpListener::bind(SocketAddr::from(([127, 0, 0, 1], port)))?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let s = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("sim-cell-world".into())
            .spawn(move || {
                while !s.load(Ordering::SeqCst) {
                    match listener.accept() {
                        Ok((stream, _)) => serve(stream, &mut tasks, &s),
                        Err(_) => std::thread::sleep(Duration::from_millis(5)),
                    }
                }
            })?;
        Ok(Self {
            addr,
            stop,
            thread: Some(thread),
        })
    }

    /// Where it serves.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

fn serve(stream: TcpStream, tasks: &mut WorldTasks, stop: &AtomicBool) {
    if stream.set_nonblocking(false).is_err() || stream.set_read_timeout(Some(Duration::from_millis(100))).is_err() {
        return;
    }
    let Ok(mut out) = stream.try_clone() else {
        return;
    };
    let mut reader = BufReader::new(stream);
    let mut partial = Vec::new();
    while !stop.load(Ordering::SeqCst) {
        let reply = match read_line_into(&mut reader, &mut partial) {
            Ok(Some(line)) => answer(tasks, line.trim()),
            Ok(None) => return,
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => continue,
            Err(e) if e.kind() == io::ErrorKind::InvalidData => json!({ "ok": false, "error": e.to_string() }),
            Err(_) => return,
        };
        let mut text = reply.to_string();
        text.push('\n');
        if out.write_all(text.as_bytes()).is_err() {
            return;
        }
        if reply["ok"] == false && reply["error"].as_str().is_some_and(|e| e.contains("bytes")) {
            // the rest of an over-long line cannot be framed: close
            close_after_error(&mut reader);
            return;
        }
    }
}

impl Drop for WorldServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A client of a world server.
#[derive(Debug)]
pub struct WorldClient {
    addr: SocketAddr,
    reader: BufReader<TcpStream>,
    out: TcpStream,
}

impl WorldClient {
    /// Connects to the world server at `addr`.
    pub fn connect(addr: SocketAddr) -> Result<Self, String> {
        let fail = |e: io::Error| format!("the emulated cell's world at {addr}: {e}");
        let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(5)).map_err(fail)?;
        stream.set_read_timeout(Some(ANSWER_TIMEOUT)).map_err(fail)?;
        let out = stream.try_clone().map_err(fail)?;
        Ok(Self {
            addr,
            reader: BufReader::new(stream),
            out,
        })
    }

    fn ask(&mut self, request: &Value) -> Result<Value, String> {
        let addr = self.addr;
        let fail = |e: String| format!("the emulated cell's world at {addr}: {e}");
        let mut text = request.to_string();
        text.push('\n');
        self.out.write_all(text.as_bytes()).map_err(|e| fail(e.to_string()))?;
        let line = read_line(&mut self.reader)
            .map_err(|e| match e.kind() {
                io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => {
                    fail(format!("no answer within {} s", ANSWER_TIMEOUT.as_secs()))
                }
                _ => fail(e.to_string()),
            })?
            .ok_or_else(|| fail("closed the connection".into()))?;
        let reply: Value =
            serde_json::from_str(line.trim()).map_err(|e| fail(format!("an answer that is not JSON: {e}")))?;
        if reply["ok"] == true {
            Ok(reply)
        } else {
            Err(fail(
                reply["error"]
                    .as_str()
                    .unwrap_or("refused without a reason")
                    .to_string(),
            ))
        }
    }

    /// See [`WorldTasks::before_ids`].
    pub fn before(&mut self, group: u64, ids: &[u8]) -> Result<(), String> {
        self.ask(&json!({ "op": "before", "group": group, "ids": ids }))
            .map(drop)
    }

    /// See [`WorldTasks::after`].
    pub fn after(&mut self, group: u64, cube: u8) -> Result<TaskWorld, String> {
        let reply = self.ask(&json!({ "op": "after", "group": group, "cube": cube }))?;
        serde_json::from_value(reply["world"].clone()).map_err(|e| {
            format!(
                "the emulated cell's world at {}: a task's world that does not parse: {e}",
                self.addr
            )
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

    use super::*;
    use crate::cell_world::CellWorld;
    use crate::experiment::{ExperimentConfig, MethodName};
    use crate::jaka::JointsTap;
    use crate::planner::HOME;
    use crate::scene_gen::SceneMode;

    fn server() -> (WorldServer, Arc<CellWorld>) {
        let world =
            Arc::new(CellWorld::new(&JAKA_ZU3, &PAPER_CELL, Arc::new(JointsTap::new(HOME)), Vec::new(), None).unwrap());
        let config = ExperimentConfig {
            method: MethodName::Ik,
            groups: 1,
            seed: 1,
            scenes: SceneMode::Paper,
            noise: None,
        };
        let tasks = WorldTasks::new(Arc::clone(&world), &config).unwrap();
        (WorldServer::spawn(tasks, 0).unwrap(), world)
    }

    #[test]
    fn a_client_sets_the_group_and_hears_what_the_world_saw() {
        let (server, world) = server();
        let mut client = WorldClient::connect(server.addr()).unwrap();
        client.before(1, &[0, 1, 2, 3, 4, 5, 6]).unwrap();
        assert_eq!(world.cubes().len(), 7, "group 1's seven cubes");
        client.before(1, &[1, 2]).unwrap();
        assert_eq!(world.cubes().iter().map(|c| c.id).collect::<Vec<_>>(), [1, 2]);
        // no close happened: nothing gripped, nothing placed, and the cube is cleared
        let w = client.after(1, 1).unwrap();
        assert!(!w.gripped && w.placed_xy_m.is_none(), "{w:?}");
        assert!(w.failure.unwrap().contains("closed on nothing"));
        assert!(world.cube(1).is_none());
    }

    #[test]
    fn a_request_that_arrives_in_pieces_across_the_read_timeout_is_one_request() {
        let (server, _) = server();
        let mut raw = TcpStream::connect(server.addr()).unwrap();
        raw.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let mut reader = BufReader::new(raw.try_clone().unwrap());
        raw.write_all(b"{\"op\":\"before\",").unwrap();
        // longer than the server's 100 ms read timeout
        std::thread::sleep(Duration::from_millis(350));
        raw.write_all(b"\"group\":1,\"ids\":[1,2]}\n").unwrap();
        let line = read_line(&mut reader).unwrap().unwrap();
        assert!(line.contains("\"ok\":true"), "{line}");
    }

    #[test]
    fn a_bad_request_gets_an_error_answer_and_an_overlong_line_closes() {
        let (server, _) = server();
        let mut raw = TcpStream::connect(server.addr()).unwrap();
        raw.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let mut reader = BufReader::new(raw.try_clone().unwrap());
        raw.write_all(b"{\"op\":\"fly\"}\n").unwrap();
        let line = read_line(&mut reader).unwrap().unwrap();
        assert!(
            line.contains("\"ok\":false") && line.contains("not a world request"),
            "{line}"
        );
        raw.write_all(&vec![b'x'; MAX_LINE + 10]).unwrap();
        raw.write_all(b"\n").unwrap();
        let line = read_line(&mut reader).unwrap().unwrap();
        assert!(line.contains("bytes"), "{line}");
        assert!(
            read_line(&mut reader).unwrap().is_none(),
            "closed after an over-long line"
        );
    }
}
