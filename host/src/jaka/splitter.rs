//! Splitting a TCP byte stream into raw JSON objects.
//!
//! The JAKA controller sends JSON objects back to back with no delimiter, and
//! TCP may cut them anywhere. [`JsonSplitter`] finds each object's end by
//! brace depth, ignoring braces inside strings (escapes respected), with a
//! bound on an object's size; [`ObjectReader`] reads objects off a socket
//! within a total deadline (a peer that trickles bytes cannot hold it past it).

use core::time::Duration;
use std::collections::VecDeque;
use std::io::{self, Read};
use std::net::TcpStream;
use std::time::Instant;

/// Largest JSON object accepted from a socket, bytes (a status message is about 2 KiB).
pub const MAX_OBJECT_LEN: usize = 64 * 1024;

/// A byte stream that is not a sequence of JSON objects.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SplitError {
    /// A byte other than whitespace or `{` between objects (reported once per run of such bytes).
    #[error("byte 0x{byte:02X} outside a JSON object")]
    Garbage {
        /// The first such byte.
        byte: u8,
    },
    /// An object longer than the bound; it is skipped to its end.
    #[error("JSON object longer than {max} bytes")]
    TooLong {
        /// The bound.
        max: usize,
    },
}

/// Splits a byte stream into JSON objects; feed it chunks as they arrive.
#[derive(Debug)]
pub struct JsonSplitter {
    buf: Vec<u8>,
    max_len: usize,
    depth: usize,
    in_string: bool,
    escape: bool,
    /// In an object that exceeded the bound: track depth, keep no bytes.
    oversize: bool,
    /// Already reported the current run of garbage.
    in_garbage: bool,
}

impl JsonSplitter {
    /// A splitter that refuses objects longer than `max_len` bytes.
    pub fn new(max_len: usize) -> Self {
        Self {
            buf: Vec::new(),
            max_len,
            depth: 0,
            in_string: false,
            escape: false,
            oversize: false,
            in_garbage: false,
        }
    }

    /// Bytes of the object begun but not yet complete.
    pub fn pending_len(&self) -> usize {
        self.buf.len()
    }

    /// Feeds `bytes`; calls `on` with each complete object (its bytes, from
    /// `{` to `}`) or error, in stream order.
    pub fn push(&mut self, bytes: &[u8], mut on: impl FnMut(Result<&[u8], SplitError>)) {
        for &b in bytes {
            if self.depth == 0 {
                if b == b'{' {
                    self.in_garbage = false;
                    self.depth = 1;
                    self.buf.clear();
                    self.buf.push(b);
                } else if !b.is_ascii_whitespace() && !self.in_garbage {
                    self.in_garbage = true;
                    on(Err(SplitError::Garbage { byte: b }));
                }
                continue;
            }
            if !self.oversize {
                if self.buf.len() == self.max_len {
                    self.oversize = true;
                    self.buf.clear();
                    on(Err(SplitError::TooLong { max: self.max_len }));
                } else {
                    self.buf.push(b);
                }
            }
            if self.in_string {
                if self.escape {
                    self.escape = false;
                } else if b == b'\\' {
                    self.escape = true;
                } else if b == b'"' {
                    self.in_string = false;
                }
                continue;
            }
            match b {
                b'"' => self.in_string = true,
                b'{' => self.depth += 1,
                b'}' => {
                    self.depth -= 1;
                    if self.depth == 0 {
                        if self.oversize {
                            self.oversize = false;
                        } else {
                            on(Ok(&self.buf));
                        }
                        self.buf.clear();
                    }
                }
                _ => {}
            }
        }
    }
}

/// Why no object could be read from a socket.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The read timeout passed with no complete object.
    #[error("no complete JSON object within the read timeout")]
    TimedOut,
    /// The peer closed the connection (with `pending` bytes of an unfinished object).
    #[error("connection closed by the peer ({pending} bytes of an unfinished object)")]
    Closed {
        /// Bytes of the object cut off.
        pending: usize,
    },
    /// The stream is not JSON objects.
    #[error(transparent)]
    Split(#[from] SplitError),
    /// The socket failed.
    #[error("socket read failed: {0}")]
    Io(#[from] io::Error),
}

/// A byte stream whose reads wait at most a set time.
pub trait TimedRead: Read {
    /// Makes the following reads wait at most `timeout` (never zero).
    fn set_wait(&mut self, timeout: Duration) -> io::Result<()>;
}

impl TimedRead for TcpStream {
    fn set_wait(&mut self, timeout: Duration) -> io::Result<()> {
        self.set_read_timeout(Some(timeout))
    }
}

/// A byte slice never waits: its end reads as a closed connection.
impl TimedRead for &[u8] {
    fn set_wait(&mut self, _timeout: Duration) -> io::Result<()> {
        Ok(())
    }
}

/// Reads JSON objects off a stream, keeping what is left of a chunk for the
/// next call. The `_into` readers hand an object over by swapping buffers
/// with the caller and keep the caller's old buffer for a later object, so a
/// reader that always uses them allocates nothing once its buffers have
/// grown to the largest object seen.
#[derive(Debug)]
pub struct ObjectReader {
    splitter: JsonSplitter,
    ready: VecDeque<Result<Vec<u8>, SplitError>>,
    /// Buffers given back by the `_into` readers, for the next objects.
    spare: Vec<Vec<u8>>,
    chunk: Box<[u8; 4096]>,
}

/// Most spare buffers a reader keeps.
const MAX_SPARE: usize = 8;
/// A new object buffer's capacity, bytes (a status message is about 1 to 2 KiB).
const BUFFER_START: usize = 4096;

/// Queues `bytes` as an object in a spare buffer (or a new one).
fn queue(ready: &mut VecDeque<Result<Vec<u8>, SplitError>>, spare: &mut Vec<Vec<u8>>, r: Result<&[u8], SplitError>) {
    ready.push_back(r.map(|bytes| {
        let mut b = spare.pop().unwrap_or_else(|| Vec::with_capacity(BUFFER_START));
        b.clear();
        b.extend_from_slice(bytes);
        b
    }));
}

impl Default for ObjectReader {
    fn default() -> Self {
        Self::new(MAX_OBJECT_LEN)
    }
}

impl ObjectReader {
    /// A reader refusing objects longer than `max_len` bytes.
    pub fn new(max_len: usize) -> Self {
        Self {
            splitter: JsonSplitter::new(max_len),
            ready: VecDeque::with_capacity(MAX_SPARE),
            spare: Vec::with_capacity(MAX_SPARE),
            chunk: Box::new([0; 4096]),
        }
    }

    /// The next object among the bytes a non-blocking `stream` has now:
    /// [`ReadError::TimedOut`] as soon as it would block (reading may go on
    /// where it stopped).
    pub fn next_available(&mut self, stream: &mut impl io::Read) -> Result<Vec<u8>, ReadError> {
        loop {
            if let Some(r) = self.ready.pop_front() {
                return r.map_err(ReadError::Split);
            }
            let n = match stream.read(&mut self.chunk[..]) {
                Ok(0) => {
                    return Err(ReadError::Closed {
                        pending: self.splitter.pending_len(),
                    });
                }
                Ok(n) => n,
                Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {
                    return Err(ReadError::TimedOut);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(ReadError::Io(e)),
            };
            let (ready, spare) = (&mut self.ready, &mut self.spare);
            self.splitter.push(&self.chunk[..n], |r| queue(ready, spare, r));
        }
    }

    /// As [`next_available`](Self::next_available), the object put in `out`
    /// (whose old buffer the reader keeps for a later object).
    pub fn next_available_into(&mut self, stream: &mut impl io::Read, out: &mut Vec<u8>) -> Result<(), ReadError> {
        let object = self.next_available(stream)?;
        self.hand_over(object, out);
        Ok(())
    }

    /// As [`next_object`](Self::next_object), the object put in `out`
    /// (whose old buffer the reader keeps for a later object).
    pub fn next_object_into(
        &mut self,
        stream: &mut impl TimedRead,
        deadline: Instant,
        out: &mut Vec<u8>,
    ) -> Result<(), ReadError> {
        let object = self.next_object(stream, deadline)?;
        self.hand_over(object, out);
        Ok(())
    }

    fn hand_over(&mut self, object: Vec<u8>, out: &mut Vec<u8>) {
        let old = core::mem::replace(out, object);
        if self.spare.len() < MAX_SPARE && old.capacity() > 0 {
            self.spare.push(old);
        }
    }

    /// The next object, read by `deadline` however the bytes come (past it:
    /// [`ReadError::TimedOut`], after which reading may go on where it stopped).
    pub fn next_object(&mut self, stream: &mut impl TimedRead, deadline: Instant) -> Result<Vec<u8>, ReadError> {
        loop {
            if let Some(r) = self.ready.pop_front() {
                return r.map_err(ReadError::Split);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(ReadError::TimedOut);
            }
            stream.set_wait(left)?;
            let n = match stream.read(&mut self.chunk[..]) {
                Ok(0) => {
                    return Err(ReadError::Closed {
                        pending: self.splitter.pending_len(),
                    });
                }
                Ok(n) => n,
                Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => continue,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(ReadError::Io(e)),
            };
            let (ready, spare) = (&mut self.ready, &mut self.spare);
            self.splitter.push(&self.chunk[..n], |r| queue(ready, spare, r));
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use proptest::prelude::*;
    use serde_json::Value;

    fn split_all(chunks: &[&[u8]], max: usize) -> Vec<Result<Vec<u8>, SplitError>> {
        let mut s = JsonSplitter::new(max);
        let mut out = Vec::new();
        for c in chunks {
            s.push(c, |r| out.push(r.map(<[u8]>::to_vec)));
        }
        out
    }

    #[test]
    fn braces_and_quotes_inside_strings_do_not_end_an_object() {
        let text = br#"{"a":"}{\"}","b":{"c":"\\"}} {"d":1}"#;
        let out = split_all(&[text], 1024);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].as_ref().unwrap(), br#"{"a":"}{\"}","b":{"c":"\\"}}"#);
        assert_eq!(out[1].as_ref().unwrap(), br#"{"d":1}"#);
    }

    #[test]
    fn an_object_cut_in_two_chunks_comes_out_whole_once() {
        let out = split_all(&[br#"{"cmdName":"po"#, br#"wer_on"}"#], 1024);
        assert_eq!(out, vec![Ok(br#"{"cmdName":"power_on"}"#.to_vec())]);
    }

    #[test]
    fn garbage_between_objects_is_reported_once_and_skipped() {
        let out = split_all(&[b"xyz{\"a\":1}]]{\"b\":2}"], 1024);
        assert_eq!(
            out,
            vec![
                Err(SplitError::Garbage { byte: b'x' }),
                Ok(b"{\"a\":1}".to_vec()),
                Err(SplitError::Garbage { byte: b']' }),
                Ok(b"{\"b\":2}".to_vec()),
            ]
        );
    }

    #[test]
    fn an_oversized_object_is_refused_and_the_next_one_still_splits() {
        let big = format!("{{\"a\":\"{}\"}}", "x".repeat(100));
        let out = split_all(&[big.as_bytes(), b"{\"b\":2}"], 32);
        assert_eq!(
            out,
            vec![Err(SplitError::TooLong { max: 32 }), Ok(b"{\"b\":2}".to_vec())]
        );
    }

    #[test]
    fn reader_reports_a_close_in_the_middle_of_an_object() {
        let mut r = ObjectReader::new(1024);
        let mut src: &[u8] = b"{\"a\":1}{\"b\":";
        let deadline = Instant::now() + Duration::from_secs(1);
        assert_eq!(r.next_object(&mut src, deadline).unwrap(), b"{\"a\":1}");
        assert!(matches!(
            r.next_object(&mut src, deadline),
            Err(ReadError::Closed { pending: 5 })
        ));
    }

    /// A peer sending one byte per read, each after a pause.
    struct Trickle(Duration);

    impl Read for Trickle {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            std::thread::sleep(self.0);
            buf[0] = b' ';
            Ok(1)
        }
    }

    impl TimedRead for Trickle {
        fn set_wait(&mut self, _timeout: Duration) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_trickling_peer_cannot_hold_a_read_past_its_deadline() {
        let mut r = ObjectReader::new(1024);
        let start = Instant::now();
        let got = r.next_object(
            &mut Trickle(Duration::from_millis(20)),
            start + Duration::from_millis(150),
        );
        assert!(matches!(got, Err(ReadError::TimedOut)), "{got:?}");
        assert!(start.elapsed() < Duration::from_millis(600), "{:?}", start.elapsed());
    }

    fn json_value() -> impl Strategy<Value = Value> {
        let leaf = prop_oneof![
            Just(Value::Null),
            any::<bool>().prop_map(Value::Bool),
            any::<i32>().prop_map(Value::from),
            // strings full of the characters that matter: braces, quotes, backslashes, unicode
            "[{}\"\\\\a-z \\u{e9}\\u{1F600}\\n]{0,12}".prop_map(Value::String),
        ];
        leaf.prop_recursive(3, 24, 4, |inner| {
            prop_oneof![
                proptest::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
                proptest::collection::btree_map("[a-z{}\"]{0,4}", inner, 0..4)
                    .prop_map(|m| Value::Object(m.into_iter().collect())),
            ]
        })
    }

    fn json_object() -> impl Strategy<Value = Value> {
        proptest::collection::btree_map("[a-zA-Z_{}\"]{1,6}", json_value(), 0..5)
            .prop_map(|m| Value::Object(m.into_iter().collect()))
    }

    proptest! {
        #[test]
        fn any_chunking_gives_the_objects_serde_reads(
            objects in proptest::collection::vec(json_object(), 0..8),
            gaps in proptest::collection::vec("[ \n\t]{0,3}", 8),
            cuts in proptest::collection::vec(any::<prop::sample::Index>(), 0..12),
        ) {
            let mut stream = Vec::new();
            for (o, g) in objects.iter().zip(gaps.iter().cycle()) {
                stream.extend_from_slice(g.as_bytes());
                stream.extend_from_slice(&serde_json::to_vec(o).unwrap());
            }
            // the reference: serde_json's own stream reader over the whole bytes
            let reference: Vec<Value> = serde_json::Deserializer::from_slice(&stream)
                .into_iter::<Value>()
                .collect::<Result<_, _>>()
                .unwrap();
            let mut at: Vec<usize> = cuts.iter().map(|c| c.index(stream.len() + 1)).collect();
            at.push(0);
            at.push(stream.len());
            at.sort_unstable();
            let chunks: Vec<&[u8]> = at.windows(2).map(|w| &stream[w[0]..w[1]]).collect();
            let got: Vec<Value> = split_all(&chunks, MAX_OBJECT_LEN)
                .into_iter()
                .map(|r| serde_json::from_slice(&r.unwrap()).unwrap())
                .collect();
            prop_assert_eq!(&got, &reference);
            prop_assert_eq!(got, objects);
        }
    }
}
