//! The agent as the closed loop's behaviour source: every 0.5 s the live frame is turned
//! into a DriveLM key frame exactly as the data generator writes one (its objects, its
//! QA graph, its bird's-eye image when the backend looks at images), a backend answers the
//! graph in stage order through the agent's runner, and the behaviour read from its B
//! answer is what the motion module is told.
//!
//! The generator labels a key frame from the recorded future; live, the future is the
//! expert's 3 s rollout from now (as the `expert` source uses). Only the ground-truth
//! answers depend on it, so only the `oracle` backend sees it: the oracle then answers the
//! expert's behaviour, and drives as the `expert` source does.

use super::behaviour::expert_behaviour_log;
use crate::agent::backend::Backend;
use crate::agent::frame::AgentFrame;
use crate::agent::prompt::ContextMode;
use crate::agent::run::{ImageResolver, RunOptions, Runner};
use crate::gvqa_gen::bev::{encode_png, render};
use crate::gvqa_gen::keyframes::WARM_UP_FRAMES;
use crate::gvqa_gen::scene::key_frame;
use crate::gvqa_gen::view::FrameView;
use crate::sim::episode::{log_frame, Episode, FrameLog, LOG_EVERY};
use crate::sim::expert::Expert;
use crate::sim::referee::RouteOutcome;
use crate::sim::world::World;
use anyhow::{Context, Result};
use drivelm_core::behavior::Behavior;
use std::collections::VecDeque;
use std::path::PathBuf;

/// Past 4 Hz frames kept for the questions that look back (the generator's warm-up).
const PAST_FRAMES: usize = WARM_UP_FRAMES;

/// What the agent source did on a route.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct AgentCounts {
    /// Frames the agent answered.
    pub frames: u64,
    /// Behaviour answers that could not be read (the previous behaviour was kept).
    pub unread: u64,
    /// Behaviours that differ from the expert's at the same moment.
    pub off_expert: u64,
}

/// An agent backend answering the live frames of one route.
pub struct AgentSource<'a> {
    runner: Runner<'a>,
    needs_images: bool,
    images: PathBuf,
    past: VecDeque<FrameLog>,
    /// What happened.
    pub counts: AgentCounts,
}

impl<'a> AgentSource<'a> {
    /// A source answering with `backend` in `context` mode; rendered images (for backends
    /// that look at them) go to `images`.
    pub fn new(backend: &'a dyn Backend, context: ContextMode, images: PathBuf) -> Self {
        let runner = Runner::new(
            backend,
            None,
            RunOptions::new(
                context,
                ImageResolver {
                    root: images.clone(),
                    prefixes: Vec::new(),
                },
            ),
        );
        AgentSource {
            runner,
            needs_images: backend.needs_images(),
            images,
            past: VecDeque::new(),
            counts: AgentCounts::default(),
        }
    }

    /// Records the world's state in the 4 Hz log (call every step; it keeps what it needs).
    pub fn observe(&mut self, world: &World, expert: &Expert) {
        if world.tick.is_multiple_of(LOG_EVERY) {
            let mut e = expert.clone();
            let d = e.decide(world);
            self.past.push_back(log_frame(world, &d));
            while self.past.len() > PAST_FRAMES {
                self.past.pop_front();
            }
        }
    }

    /// The behaviour the backend answers for the world's current frame (`previous` when
    /// its answer cannot be read), with `expert` in its current state; `name` names the
    /// frame (and its image).
    pub fn behaviour(
        &mut self,
        world: &World,
        expert: &Expert,
        previous: Option<Behavior>,
        name: &str,
    ) -> Result<Option<Behavior>> {
        let (expert_b, future) = expert_behaviour_log(world, expert);
        let mut frames: Vec<FrameLog> = self.past.iter().cloned().collect();
        // The current frame is the last observed one when this step was logged.
        let index = frames.len().saturating_sub(1);
        frames.extend(future);
        let ep = Episode {
            world: world.clone(),
            frames,
            outcome: RouteOutcome::default(),
        };
        let view = FrameView::new(&ep, index);
        let image = if self.needs_images {
            let path = self.images.join(format!("{name}.png"));
            let png = encode_png(&render(&view))?;
            crate::atomic::write_atomic(&path, |w| Ok(std::io::Write::write_all(w, &png)?))
                .with_context(|| format!("{}: cannot write", path.display()))?;
            Some(path.display().to_string())
        } else {
            None
        };
        let kf = key_frame(&view, image.as_deref())?;
        let frame = AgentFrame::new("live", name, &kf.qa, &kf);
        let (records, _) = self.runner.run_chunk(&[&frame]);
        self.counts.frames += 1;
        let read = records
            .first()
            .and_then(|r| r.behavior.as_ref())
            .and_then(|b| b.predicted);
        if read.is_none() {
            self.counts.unread += 1;
        }
        let b = read.or(previous);
        self.counts.off_expert += u64::from(b != expert_b);
        Ok(b)
    }
}
