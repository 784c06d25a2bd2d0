//! The module's logic, the same on the Cortex-M4 and on the host-simulated target: bytes
//! in from the link, frames decoded, requests planned by the core runtime and its guard,
//! reply frames out. No heap: the planner, its arena and the frame buffers are fixed.
//!
//! Every request gets exactly one reply: a [`Message::Response`], or a [`Message::Error`]
//! (out of range, over the budget, a model fault; sequence number 0 when the frame could
//! not be read at all, since its number is then unknown).

use drivelm_core::container::Container;
use drivelm_core::link::{
    self, encode, Decoder, ErrorCode, ErrorReply, LinkError, LinkResponse, Message, ModuleInfo,
    ModuleStatus, MAX_FRAME_LEN, PROTOCOL_VERSION,
};
use drivelm_core::motion::{Arena, ModelError, MotionModel, MotionPlanner};

/// What the module needs from the board it runs on.
pub trait Board {
    /// A monotonic cost counter, in the unit of [`LinkResponse::cost`] (instructions on the
    /// device, nanoseconds on the host).
    fn now(&mut self) -> u64;
    /// Flash, static RAM and the deepest stack use so far, bytes (0 where unknown).
    fn memory(&mut self) -> (u32, u32, u32);
}

/// The module: a planner over a container and the state of its link.
pub struct Module<'m> {
    planner: MotionPlanner<'m>,
    arena: Arena<'m>,
    decoder: Decoder,
    info: ModuleInfo,
    budget: u64,
    status: ModuleStatus,
}

/// The model id of a container: its CRC-32 trailer (its last four bytes, little-endian).
fn model_id(container: &[u8]) -> u32 {
    match container
        .len()
        .checked_sub(4)
        .and_then(|at| container.get(at..))
    {
        Some([a, b, c, d]) => u32::from_le_bytes([*a, *b, *c, *d]),
        _ => 0,
    }
}

impl<'m> Module<'m> {
    /// A module planning with the model in `container`, in `arena`, answering `OverBudget`
    /// for a plan that costs more than `budget` (the watchdog's limit per request).
    pub fn new(container: &'m [u8], arena: Arena<'m>, budget: u64) -> Result<Self, ModelError> {
        let c = Container::parse(container)?;
        let model = MotionModel::from_container(&c)?;
        let (arena_f32, arena_bytes) = model.arena_len();
        let info = ModuleInfo {
            version: PROTOCOL_VERSION,
            model_id: model_id(container),
            arena_f32: u32::try_from(arena_f32).unwrap_or(u32::MAX),
            arena_bytes: u32::try_from(arena_bytes).unwrap_or(u32::MAX),
        };
        Ok(Module {
            planner: MotionPlanner::new(model),
            arena,
            decoder: Decoder::new(),
            info,
            budget,
            status: ModuleStatus {
                budget: u32::try_from(budget).unwrap_or(u32::MAX),
                ..ModuleStatus::default()
            },
        })
    }

    /// What the module runs.
    pub fn info(&self) -> ModuleInfo {
        self.info
    }

    /// The frame a module sends unasked when it starts ([`Message::Version`]).
    pub fn announce(&self, send: &mut impl FnMut(&[u8])) {
        self.send(&Message::Version(self.info), send);
    }

    /// Takes received bytes; every reply frame goes to `send`, in order.
    pub fn receive(&mut self, bytes: &[u8], board: &mut impl Board, send: &mut impl FnMut(&[u8])) {
        let mut rest = bytes;
        while !rest.is_empty() {
            let (decoded, remaining) = self.decoder.feed(rest);
            rest = remaining;
            if let Some(decoded) = decoded {
                if let Some(reply) = self.answer(decoded, board) {
                    self.send(&reply, send);
                }
            }
        }
    }

    fn send(&self, message: &Message, send: &mut impl FnMut(&[u8])) {
        let mut buf = [0u8; MAX_FRAME_LEN];
        // Every module message fits a frame (the link tests check the largest).
        if let Ok(frame) = encode(message, &mut buf) {
            send(frame);
        }
    }

    /// The reply to one decoded frame, if it gets one.
    fn answer(
        &mut self,
        decoded: Result<Message, LinkError>,
        board: &mut impl Board,
    ) -> Option<Message> {
        let error = |seq, code| Some(Message::Error(ErrorReply { seq, code }));
        let message = match decoded {
            Ok(m) => m,
            Err(LinkError::OutOfRange(_)) => {
                self.status.requests += 1;
                self.status.errors += 1;
                return error(0, ErrorCode::BadRequest);
            }
            Err(LinkError::UnknownVersion(_)) => {
                self.status.bad_frames += 1;
                return error(0, ErrorCode::UnsupportedVersion);
            }
            Err(_) => {
                self.status.bad_frames += 1;
                return error(0, ErrorCode::BadFrame);
            }
        };
        match message {
            Message::Hello { .. } => Some(Message::Version(self.info)),
            Message::StatusQuery => Some(self.status_reply(board)),
            Message::Configure(c) => {
                self.planner.set_behavior_lock(c.behavior_lock);
                Some(self.status_reply(board))
            }
            Message::Request(r) => {
                self.status.requests += 1;
                Some(self.plan(&r, board))
            }
            // Messages only a module sends: the host is confused, or the line echoes.
            Message::Version(_) | Message::Response(_) | Message::Error(_) | Message::Status(_) => {
                self.status.bad_frames += 1;
                error(0, ErrorCode::BadFrame)
            }
        }
    }

    fn status_reply(&self, board: &mut impl Board) -> Message {
        let (flash, ram_static, stack_peak) = board.memory();
        Message::Status(ModuleStatus {
            flash,
            ram_static,
            stack_peak,
            behavior_lock: self.planner.behavior_lock(),
            ..self.status
        })
    }

    fn plan(&mut self, r: &link::LinkRequest, board: &mut impl Board) -> Message {
        let fail = |status: &mut ModuleStatus, code| {
            status.errors += 1;
            Message::Error(ErrorReply { seq: r.seq, code })
        };
        let Ok(req) = r.motion_request() else {
            return fail(&mut self.status, ErrorCode::BadRequest);
        };
        let start = board.now();
        let plan = self.planner.plan(&req, &mut self.arena);
        let cost = board.now().saturating_sub(start);
        let cost32 = u32::try_from(cost).unwrap_or(u32::MAX);
        self.status.max_cost = self.status.max_cost.max(cost32);
        match plan {
            Err(_) => fail(&mut self.status, ErrorCode::ModelFault),
            Ok(_) if cost > self.budget => {
                self.status.over_budget += 1;
                fail(&mut self.status, ErrorCode::OverBudget)
            }
            Ok(p) => {
                self.status.planned += 1;
                Message::Response(LinkResponse::from_plan(r.seq, &p, cost32))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::shipped::{ARENA_BYTES, ARENA_F32, MODEL};
    use drivelm_core::workload::generator;
    use drivelm_core::workload::motion::generate_request;
    use std::vec;
    use std::vec::Vec;

    /// A board whose clock advances `step` per reading.
    struct Ticks {
        now: u64,
        step: u64,
    }

    impl Board for Ticks {
        fn now(&mut self) -> u64 {
            self.now += self.step;
            self.now
        }
        fn memory(&mut self) -> (u32, u32, u32) {
            (1, 2, 3)
        }
    }

    fn frame(m: &Message) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        encode(m, &mut buf).unwrap().to_vec()
    }

    /// Every reply to `input`, decoded.
    fn replies(module: &mut Module<'_>, board: &mut Ticks, input: &[u8]) -> Vec<Message> {
        let mut out = Vec::new();
        module.receive(input, board, &mut |f| out.extend_from_slice(f));
        let mut d = Decoder::new();
        let mut rest = &out[..];
        let mut got = Vec::new();
        while !rest.is_empty() {
            let (m, r) = d.feed(rest);
            rest = r;
            if let Some(m) = m {
                got.push(m.unwrap());
            }
        }
        got
    }

    #[test]
    fn every_frame_gets_its_reply_and_the_counters_follow() {
        let (mut f, mut b) = (vec![0.0f32; ARENA_F32], vec![0u8; ARENA_BYTES]);
        let mut m = Module::new(&MODEL.0, Arena::new(&mut f, &mut b), 100).unwrap();
        let mut board = Ticks { now: 0, step: 40 };
        let req = generate_request(&mut generator(3)).to_link(5);
        let mut bad = req.clone();
        bad.command = 200;
        let mut input = frame(&Message::Hello {
            version: PROTOCOL_VERSION,
        });
        input.extend(frame(&Message::Request(req.clone())));
        input.extend([0x07, 0x01, 0x02, 0x00]);
        input.extend(frame(&Message::Request(bad)));
        input.extend(frame(&Message::StatusQuery));
        let got = replies(&mut m, &mut board, &input);
        assert_eq!(got.len(), 5, "{got:?}");
        assert_eq!(got[0], Message::Version(m.info()));
        assert!(matches!(&got[1], Message::Response(r) if r.seq == 5 && r.cost == 40));
        let err = |seq, code| Message::Error(ErrorReply { seq, code });
        assert_eq!(got[2], err(0, ErrorCode::BadFrame));
        assert_eq!(got[3], err(0, ErrorCode::BadRequest));
        let Message::Status(s) = got[4] else {
            panic!("{:?}", got[4])
        };
        assert_eq!(
            (s.requests, s.planned, s.errors, s.bad_frames),
            (2, 1, 1, 1)
        );
        assert_eq!(
            (s.max_cost, s.budget, s.flash, s.ram_static, s.stack_peak),
            (40, 100, 1, 2, 3)
        );

        // A plan that costs more than the budget is refused, however good it is.
        board.step = 101;
        let got = replies(&mut m, &mut board, &frame(&Message::Request(req)));
        assert_eq!(got, vec![err(5, ErrorCode::OverBudget)]);
    }
}
