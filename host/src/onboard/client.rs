//! The link client: one request in flight at a time, numbered; each waits at most the
//! client's timeout. A request not answered in time, answered with a frame that does not
//! decode, refused by the module, lost to a module reset or to a closed link ends in a
//! [`Fallback`] (the caller then drives [`fallback_trajectory`]) and is counted; the next
//! request goes on as usual, and a late answer to an earlier request is recognised by its
//! number and dropped.

use drivelm_core::link::{
    encode, Decoder, ErrorCode, LinkError, LinkRequest, LinkResponse, Message, ModuleConfig,
    ModuleInfo, ModuleStatus, MAX_FRAME_LEN, PROTOCOL_VERSION,
};
use drivelm_core::motion::guard::braking;
use drivelm_core::{Trajectory, HORIZON};
use serde::Serialize;
use std::io::{Read, Write};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// Deceleration of the host's fallback, m/s^2: firm but within the comfort bound of
/// Bench2Drive (longitudinal acceleration down to -4.05 m/s^2), since the module is only
/// late, not the world dangerous.
pub const FALLBACK_DECEL: f32 = 4.0;

/// Why a request ended without a plan.
#[derive(Debug, Clone, PartialEq)]
pub enum Fallback {
    /// No answer within the timeout.
    Timeout,
    /// A frame came back that does not decode.
    BadFrame(LinkError),
    /// The module answered with an error.
    Module(ErrorCode),
    /// The module announced itself again: it restarted and lost the request.
    Reset,
    /// The link is closed (or writing to it failed).
    Disconnected,
}

impl std::fmt::Display for Fallback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fallback::Timeout => f.write_str("no answer within the timeout"),
            Fallback::BadFrame(e) => write!(f, "bad frame from the module: {e}"),
            Fallback::Module(c) => write!(f, "the module refused the request: {c:?}"),
            Fallback::Reset => f.write_str("the module restarted"),
            Fallback::Disconnected => f.write_str("the link is closed"),
        }
    }
}

/// What the client has seen, by outcome.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LinkCounts {
    /// Requests sent (or attempted).
    pub requests: u64,
    /// Requests answered with a plan.
    pub planned: u64,
    /// Fallbacks: timeouts.
    pub timeouts: u64,
    /// Fallbacks: frames that did not decode.
    pub bad_frames: u64,
    /// Fallbacks: errors the module answered.
    pub module_errors: u64,
    /// Fallbacks: module restarts seen during a request.
    pub resets: u64,
    /// Fallbacks: the link was closed.
    pub disconnected: u64,
    /// Answers that came after their request had timed out (dropped).
    pub late: u64,
}

impl LinkCounts {
    /// Requests that ended in a fallback.
    pub fn fallbacks(&self) -> u64 {
        self.timeouts + self.bad_frames + self.module_errors + self.resets + self.disconnected
    }
}

/// What the reader thread hands over.
enum Incoming {
    // Boxed: a message is 600-odd bytes (its request's agents inline, for the device).
    Message(Box<Message>),
    Bad(LinkError),
    Closed,
}

/// A client of one module over a byte stream.
pub struct ModuleClient {
    writer: Box<dyn Write + Send>,
    incoming: Receiver<Incoming>,
    closed: bool,
    next_seq: u32,
    timeout: Duration,
    counts: LinkCounts,
}

impl ModuleClient {
    /// A client reading the module's frames from `reader` (on a thread of its own) and
    /// writing requests to `writer`; each request waits at most `timeout`.
    pub fn new(
        reader: impl Read + Send + 'static,
        writer: impl Write + Send + 'static,
        timeout: Duration,
    ) -> ModuleClient {
        let (tx, incoming) = channel();
        // The reader ends when its stream does (detached: a stream the caller keeps open
        // must not hold up dropping the client).
        std::thread::spawn(move || {
            let mut reader = reader;
            let mut decoder = Decoder::new();
            let mut buf = [0u8; 1024];
            loop {
                let n = match reader.read(&mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(n) => n,
                };
                let mut rest = &buf[..n];
                while !rest.is_empty() {
                    let (decoded, remaining) = decoder.feed(rest);
                    rest = remaining;
                    let item = match decoded {
                        Some(Ok(m)) => Incoming::Message(Box::new(m)),
                        Some(Err(e)) => Incoming::Bad(e),
                        None => continue,
                    };
                    if tx.send(item).is_err() {
                        return;
                    }
                }
            }
            let _ = tx.send(Incoming::Closed);
        });
        ModuleClient {
            writer: Box::new(writer),
            incoming,
            closed: false,
            next_seq: 1,
            timeout,
            counts: LinkCounts::default(),
        }
    }

    /// The counts so far.
    pub fn counts(&self) -> LinkCounts {
        self.counts
    }

    /// Says hello and waits for the module's version (within the timeout); a module that
    /// speaks another protocol version is refused. A status query follows the hello: the
    /// module answers in order, so every `Version` it sent before (the one it announces at
    /// start as well as the hello's) is read by the time its status arrives, and a later
    /// `Version` means a reset.
    pub fn handshake(&mut self) -> Result<ModuleInfo, Fallback> {
        self.send(&Message::Hello {
            version: PROTOCOL_VERSION,
        })?;
        self.send(&Message::StatusQuery)?;
        let deadline = Instant::now() + self.timeout;
        let mut info = None;
        loop {
            match self.next(deadline)? {
                Message::Version(i) => info = Some(i),
                Message::Status(_) => break,
                _ => self.counts.late += 1,
            }
        }
        match info {
            Some(i) if i.version == PROTOCOL_VERSION => Ok(i),
            Some(_) => Err(Fallback::Module(ErrorCode::UnsupportedVersion)),
            None => Err(Fallback::Timeout),
        }
    }

    /// Plans `request` on the module (its `seq` is set by the client).
    pub fn plan(&mut self, mut request: LinkRequest) -> Result<LinkResponse, Fallback> {
        self.counts.requests += 1;
        let seq = self.take_seq();
        request.seq = seq;
        let outcome = self.exchange(&Message::Request(request), |m| match m {
            Message::Response(r) if r.seq == seq => Some(Ok(r)),
            Message::Error(e) if e.seq == seq || e.seq == 0 => Some(Err(Fallback::Module(e.code))),
            _ => None,
        });
        match &outcome {
            Ok(_) => self.counts.planned += 1,
            Err(f) => self.count(f),
        }
        outcome
    }

    /// Sets how the module plans; returns its status after the change.
    pub fn configure(&mut self, config: ModuleConfig) -> Result<ModuleStatus, Fallback> {
        self.exchange(&Message::Configure(config), |m| match m {
            Message::Status(s) => Some(Ok(s)),
            _ => None,
        })
    }

    /// The module's counters and memory use.
    pub fn status(&mut self) -> Result<ModuleStatus, Fallback> {
        self.exchange(&Message::StatusQuery, |m| match m {
            Message::Status(s) => Some(Ok(s)),
            _ => None,
        })
    }

    fn count(&mut self, f: &Fallback) {
        let c = &mut self.counts;
        match f {
            Fallback::Timeout => c.timeouts += 1,
            Fallback::BadFrame(_) => c.bad_frames += 1,
            Fallback::Module(_) => c.module_errors += 1,
            Fallback::Reset => c.resets += 1,
            Fallback::Disconnected => c.disconnected += 1,
        }
    }

    fn take_seq(&mut self) -> u32 {
        let seq = self.next_seq;
        // 0 is the number of "a request whose frame could not be read": never used.
        self.next_seq = self.next_seq.checked_add(1).unwrap_or(1);
        seq
    }

    /// Sends `message`, then waits for the reply `answers` recognises; other messages in
    /// between are late answers to earlier requests.
    fn exchange<T>(
        &mut self,
        message: &Message,
        answers: impl Fn(Message) -> Option<Result<T, Fallback>>,
    ) -> Result<T, Fallback> {
        self.send(message)?;
        let deadline = Instant::now() + self.timeout;
        loop {
            let m = self.next(deadline)?;
            if matches!(m, Message::Version(_)) {
                return Err(Fallback::Reset);
            }
            match answers(m) {
                Some(result) => return result,
                None => self.counts.late += 1,
            }
        }
    }

    fn send(&mut self, message: &Message) -> Result<(), Fallback> {
        if self.closed {
            return Err(Fallback::Disconnected);
        }
        let mut buf = [0u8; MAX_FRAME_LEN];
        // Every message the client builds fits a frame (the link tests check the largest).
        let frame = encode(message, &mut buf).map_err(Fallback::BadFrame)?;
        let sent = self
            .writer
            .write_all(frame)
            .and_then(|()| self.writer.flush());
        if sent.is_err() {
            self.closed = true;
            return Err(Fallback::Disconnected);
        }
        Ok(())
    }

    /// The next decoded message before `deadline`.
    fn next(&mut self, deadline: Instant) -> Result<Message, Fallback> {
        if self.closed {
            return Err(Fallback::Disconnected);
        }
        let left = deadline.saturating_duration_since(Instant::now());
        match self.incoming.recv_timeout(left) {
            Ok(Incoming::Message(m)) => Ok(*m),
            Ok(Incoming::Bad(e)) => Err(Fallback::BadFrame(e)),
            Ok(Incoming::Closed) | Err(RecvTimeoutError::Disconnected) => {
                self.closed = true;
                Err(Fallback::Disconnected)
            }
            Err(RecvTimeoutError::Timeout) => Err(Fallback::Timeout),
        }
    }
}

/// What the host drives when a request fell back: braking at [`FALLBACK_DECEL`] from the
/// request's speed along the last plan the module gave (straight ahead without one).
pub fn fallback_trajectory(
    request: &LinkRequest,
    last_plan: Option<&Trajectory<HORIZON>>,
) -> Trajectory<HORIZON> {
    braking(last_plan, request.speed.unwrap_or(0.0), FALLBACK_DECEL)
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivelm_core::link::ErrorReply;
    use std::os::unix::net::UnixStream;

    // Generous, so that a loaded machine does not turn a prompt answer into a timeout;
    // the late answer comes 300 ms after its deadline, 200 ms before the next one.
    const TIMEOUT: Duration = Duration::from_millis(500);

    fn request() -> LinkRequest {
        LinkRequest {
            seq: 0,
            behavior: Some((2, 2)),
            speed: Some(6.0),
            acceleration: None,
            yaw_rate: None,
            command: 0,
            agents: Default::default(),
            light: None,
        }
    }

    fn response(seq: u32) -> Message {
        Message::Response(LinkResponse {
            seq,
            waypoints: core::array::from_fn(|i| [0.0, 3.0 * (i + 1) as f32]),
            flags: 0,
            behavior: (2, 2),
            cost: 1,
        })
    }

    fn frame(m: &Message) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        encode(m, &mut buf).unwrap().to_vec()
    }

    /// What the scripted module does with its n-th request.
    #[derive(Clone, Copy)]
    enum Act {
        Answer,
        Stall,
        AnswerLate,
        Garbage,
        Reset,
        Refuse,
        Close,
    }

    /// A module double: reads requests with the real decoder and acts out `script`.
    fn scripted(script: Vec<Act>) -> ModuleClient {
        let (ours, theirs) = UnixStream::pair().unwrap();
        std::thread::spawn(move || {
            let mut out = theirs.try_clone().unwrap();
            let mut input = theirs;
            let mut decoder = Decoder::new();
            let mut acts = script.into_iter();
            let mut buf = [0u8; 1024];
            loop {
                let Ok(n) = input.read(&mut buf) else { return };
                if n == 0 {
                    return;
                }
                let mut rest = &buf[..n];
                while !rest.is_empty() {
                    let (decoded, remaining) = decoder.feed(rest);
                    rest = remaining;
                    let Some(Ok(Message::Request(r))) = decoded else {
                        continue;
                    };
                    let reply = match acts.next().unwrap_or(Act::Answer) {
                        Act::Answer => frame(&response(r.seq)),
                        Act::Stall => continue,
                        Act::AnswerLate => {
                            std::thread::sleep(TIMEOUT + Duration::from_millis(300));
                            frame(&response(r.seq))
                        }
                        Act::Garbage => vec![0x13, 0x37, 0xFF, 0x42, 0x00],
                        Act::Reset => frame(&Message::Version(ModuleInfo {
                            version: PROTOCOL_VERSION,
                            model_id: 7,
                            arena_f32: 1,
                            arena_bytes: 1,
                        })),
                        Act::Refuse => frame(&Message::Error(ErrorReply {
                            seq: r.seq,
                            code: ErrorCode::OverBudget,
                        })),
                        Act::Close => return,
                    };
                    if out.write_all(&reply).is_err() {
                        return;
                    }
                }
            }
        });
        let reader = ours.try_clone().unwrap();
        ModuleClient::new(reader, ours, TIMEOUT)
    }

    #[test]
    fn every_fault_falls_back_is_counted_and_the_next_request_goes_on() {
        use Act::*;
        let mut c = scripted(vec![
            Answer, Stall, AnswerLate, Answer, Garbage, Answer, Reset, Refuse, Answer, Close,
        ]);
        let mut outcomes = Vec::new();
        for _ in 0..11 {
            outcomes.push(c.plan(request()).map(|r| r.seq));
        }
        assert_eq!(
            outcomes,
            vec![
                Ok(1),
                Err(Fallback::Timeout),
                Err(Fallback::Timeout),
                Ok(4),
                Err(Fallback::BadFrame(LinkError::BadFrame)),
                Ok(6),
                Err(Fallback::Reset),
                Err(Fallback::Module(ErrorCode::OverBudget)),
                Ok(9),
                Err(Fallback::Disconnected),
                Err(Fallback::Disconnected),
            ]
        );
        let n = c.counts();
        assert_eq!(
            (n.requests, n.planned, n.timeouts, n.bad_frames, n.resets),
            (11, 4, 2, 1, 1)
        );
        assert_eq!((n.module_errors, n.disconnected, n.fallbacks()), (1, 2, 7));
        // The late answer to request 3 arrived while request 4 was waiting: dropped.
        assert_eq!(n.late, 1);
    }

    #[test]
    fn the_fallback_brakes_along_the_last_plan_and_stops() {
        let path = Trajectory::from_xy(&[
            [0.0, 3.0],
            [1.0, 6.0],
            [2.0, 9.0],
            [3.0, 12.0],
            [4.0, 15.0],
            [5.0, 18.0],
        ])
        .unwrap();
        let t = fallback_trajectory(&request(), Some(&path));
        let p = t.points();
        // 6 m/s at 4 m/s^2 stops after 1.5 s, 4.5 m along the path: 3 m up the first
        // segment, then 1.5 m along the second.
        let stop = 6.0 * 1.5 - 0.5 * FALLBACK_DECEL * 1.5 * 1.5;
        assert_eq!(stop, 4.5);
        let second = (path.points()[1] - path.points()[0]) * (1.5 / 10f32.sqrt());
        let want = path.points()[0] + second;
        assert!((p[5] - want).length() < 1e-4, "{:?} {want:?}", p[5]);
        assert_eq!(p[2], p[5], "stopped from 1.5 s on");
        let straight = fallback_trajectory(&request(), None);
        assert_eq!((straight.points()[5].x, straight.points()[5].y), (0.0, 4.5));
    }
}
