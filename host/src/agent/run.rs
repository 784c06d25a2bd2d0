//! The runner: answers a chunk of key frames through a backend, wave by wave, then reads
//! the behaviour and plans the motion.
//!
//! A frame's QAs are asked in waves ([`QaGraph::waves`]): wave 0 holds every QA that waits
//! for no answer of the agent (all of them in `none` and `gt` modes), wave k the QAs whose
//! latest context parent is in wave k - 1, so the answering order is always parents first.
//! A QA whose context parent has no answer is not asked (an error item).
//!
//! Two schedules give the same records ([`Pipeline`]). For a backend that gains from large
//! batches (a remote server keeps many requests in flight), one call answers a wave across
//! the whole chunk, and each phase runs across the chunk in turn. A backend that answers in
//! microseconds gains nothing from that, and there the phases that run on one thread
//! (gathering a wave's prompts) left the other threads idle: such frames go through every
//! phase one at a time, side by side on the pool (the runner's share of the work is a third
//! lower in `none` and a quarter lower in `graph` than phase by phase, two threads, the
//! `agent_speed` bench).

use super::backend::{Backend, BackendError, Image, Query, Reply};
use super::behavior;
use super::ego::{ego_answer, ego_pair};
use super::file_index::FileIndex;
use super::frame::AgentFrame;
use super::graph::QaGraph;
use super::motion::MotionStage;
use super::prompt::{ContextMode, ContextPair, Prompt, QuestionWise};
use super::record::{
    BehaviorRecord, ErrorKind, FrameRecord, ImageRecord, QaError, QaRecord, StageSeconds,
    StageTokens,
};
use crate::dataset::Stage;
use drivelm_core::motion::MotionRequest;
use drivelm_core::{Trajectory, HORIZON};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Where image paths of the data point to on this machine.
#[derive(Debug, Clone)]
pub struct ImageResolver {
    /// Relative paths are taken from here (the data file's folder by default).
    pub root: PathBuf,
    /// Prefix rewrites `FROM -> TO`, the first that matches applied before `root`.
    pub prefixes: Vec<(String, String)>,
}

impl ImageResolver {
    /// The file an image path of the data names.
    pub fn resolve(&self, path: &str) -> PathBuf {
        let rewritten = self.prefixes.iter().find_map(|(from, to)| {
            path.strip_prefix(from.as_str())
                .map(|rest| format!("{to}{rest}"))
        });
        let p = Path::new(rewritten.as_deref().unwrap_or(path));
        if p.is_absolute() {
            return p.to_path_buf();
        }
        // One allocation: `join` would copy the root and then grow it.
        let root = self.root.as_os_str();
        let mut out = PathBuf::with_capacity(root.len() + 1 + p.as_os_str().len());
        out.push(&self.root);
        out.push(p);
        out
    }
}

/// How a run answers.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Context mode.
    pub context: ContextMode,
    /// System message for chat backends.
    pub system: Option<String>,
    /// Image paths.
    pub images: ImageResolver,
    /// Give every question the ego's speed and acceleration as a first context pair
    /// ([`super::ego`]; an extra input beyond the paper's setting).
    pub ego_state: bool,
    /// The latest stage the behaviour question's context may hold (the question-wise
    /// ablation); `None`: every context parent the mode gives.
    pub behavior_context: Option<QuestionWise>,
    /// How a chunk's work is scheduled.
    pub pipeline: Pipeline,
}

/// How the runner schedules a chunk's work (the records are the same either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pipeline {
    /// As the backend prefers ([`Backend::batches_across_frames`]).
    #[default]
    Auto,
    /// Phase by phase across the chunk, each wave of every frame in one backend call.
    Chunk,
    /// Frame by frame: each frame through every phase on one thread, frames side by side.
    Frames,
}

impl RunOptions {
    /// Options for `context` reading images through `images`, without a system message,
    /// the ego state or a limit on the behaviour's context.
    pub fn new(context: ContextMode, images: ImageResolver) -> RunOptions {
        RunOptions {
            context,
            system: None,
            images,
            ego_state: false,
            behavior_context: None,
            pipeline: Pipeline::Auto,
        }
    }
}

/// Time spent in one chunk, seconds: in backend calls, in planning, and in all the rest
/// (graph, prompts, reading answers, records): the runner's own overhead. Where the chunk
/// runs phase by phase ([`Pipeline::Chunk`]) these are the phases' wall times; where it
/// runs frame by frame, each frame's times summed over the frames, which threads answer
/// side by side (so `total` may exceed `wall`). Either way `overhead() / total` is the
/// runner's share of the work.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChunkTiming {
    /// Wall time of the whole chunk.
    pub wall: f64,
    /// Time of all the work.
    pub total: f64,
    /// Wall time inside `Backend::answer`.
    pub backend: f64,
    /// Wall time of the motion stage.
    pub motion: f64,
    /// Of the rest: building graphs, contexts and reading images.
    pub prepare: f64,
    /// Of the rest: building prompts and batches.
    pub prompts: f64,
    /// Of the rest: reading the behaviour answers and building the planner's requests.
    pub reading: f64,
    /// Of the rest: assembling records.
    pub records: f64,
}

impl ChunkTiming {
    /// The runner's own time: everything but the backend and the motion stage.
    pub fn overhead(&self) -> f64 {
        (self.total - self.backend - self.motion).max(0.0)
    }

    /// Adds another chunk's times.
    pub fn add(&mut self, o: &ChunkTiming) {
        self.wall += o.wall;
        self.total += o.total;
        self.backend += o.backend;
        self.motion += o.motion;
        self.prepare += o.prepare;
        self.prompts += o.prompts;
        self.reading += o.reading;
        self.records += o.records;
    }
}

/// A frame being answered.
struct Work<'f> {
    frame: &'f AgentFrame,
    /// The graph's answering order and edges (its parents live on in `context`).
    order: Vec<usize>,
    edges: Vec<super::graph::Edge>,
    context: Vec<Vec<usize>>,
    waves: Vec<usize>,
    /// The QAs by wave, in answering order within each: wave `k` is
    /// `by_wave[wave_starts[k]..wave_starts[k + 1]]`.
    by_wave: Vec<usize>,
    wave_starts: Vec<usize>,
    images: Vec<Image>,
    image_records: Vec<ImageRecord>,
    /// The answer of the ego-state pair, when the run gives it.
    ego: Option<String>,
    /// The behaviour QA (the first), if the frame has one.
    behavior_qa: Option<usize>,
    issues: Vec<String>,
    /// Why the frame's QAs are not asked at all, and whether a resume should retry.
    blocked: Option<(String, bool)>,
    results: Vec<Option<Result<Reply, BackendError>>>,
    not_asked: Vec<Option<String>>,
}

impl Work<'_> {
    fn answer(&self, qa: usize) -> Option<&str> {
        answer_of(&self.results, qa)
    }

    /// The QAs of `wave` to ask, in answering order (none when the frame is blocked).
    fn wave(&self, wave: usize) -> &[usize] {
        if self.blocked.is_some() {
            return &[];
        }
        match (self.wave_starts.get(wave), self.wave_starts.get(wave + 1)) {
            (Some(&start), Some(&end)) => &self.by_wave[start..end],
            _ => &[],
        }
    }
}

/// The answer QA `qa` got, if any.
fn answer_of(results: &[Option<Result<Reply, BackendError>>], qa: usize) -> Option<&str> {
    match results.get(qa) {
        Some(Some(Ok(r))) => Some(r.text.as_str()),
        _ => None,
    }
}

/// A QA's context pairs gathered: their range of the wave plan's pairs, or the first
/// parent without an answer.
type Gathered = Result<std::ops::Range<usize>, usize>;

/// One frame's share of a wave's batch: which QAs, and the context pairs they borrow.
#[derive(Default)]
struct WavePlan<'w> {
    asks: WaveAsks,
    pairs: Vec<ContextPair<'w>>,
}

/// Which QAs of a frame a wave asks (each with its range of the plan's pairs), and which
/// it cannot ask, and why.
#[derive(Default)]
struct WaveAsks {
    asked: Vec<(usize, std::ops::Range<usize>)>,
    not_asked: Vec<(usize, String)>,
}

/// The answering machinery of a run.
pub struct Runner<'a> {
    backend: &'a dyn Backend,
    motion: Option<&'a MotionStage<'a>>,
    options: RunOptions,
    /// Which image files exist (for backends that do not read them).
    files: FileIndex,
    /// The options' image paths with the root made absolute once, not per image.
    images: ImageResolver,
    /// Planning scratch memory, lent to each task of the pool and given back, so that it
    /// is allocated once per task running at a time, not once per task of every chunk.
    scratch: ScratchPool,
}

impl<'a> Runner<'a> {
    /// A runner over `backend`, planning with `motion` when given.
    pub fn new(
        backend: &'a dyn Backend,
        motion: Option<&'a MotionStage<'a>>,
        options: RunOptions,
    ) -> Self {
        let mut images = options.images.clone();
        images.root = std::path::absolute(&images.root).unwrap_or(images.root);
        Runner {
            backend,
            motion,
            options,
            files: FileIndex::new(),
            images,
            scratch: ScratchPool::default(),
        }
    }

    /// The options.
    pub fn options(&self) -> &RunOptions {
        &self.options
    }

    /// Answers a chunk of frames; one record per frame, in order.
    pub fn run_chunk(&self, frames: &[&AgentFrame]) -> (Vec<FrameRecord>, ChunkTiming) {
        let frame_by_frame = match self.options.pipeline {
            Pipeline::Auto => !self.backend.batches_across_frames(),
            Pipeline::Chunk => false,
            Pipeline::Frames => true,
        };
        if frame_by_frame {
            self.run_frames(frames)
        } else {
            self.run_phases(frames)
        }
    }

    /// [`Pipeline::Frames`]: every frame through all phases on one thread of the pool.
    fn run_frames(&self, frames: &[&AgentFrame]) -> (Vec<FrameRecord>, ChunkTiming) {
        let started = Instant::now();
        let answered: Vec<(FrameRecord, ChunkTiming)> = frames
            .par_iter()
            .map_init(
                || {
                    self.motion
                        .map(|stage| self.scratch.lend(|| stage.scratch()))
                },
                |scratch, f| self.run_frame(f, scratch.as_mut().map(Lease::get)),
            )
            .collect();
        let mut timing = ChunkTiming::default();
        let mut records = Vec::with_capacity(answered.len());
        for (r, t) in answered {
            timing.add(&t);
            records.push(r);
        }
        timing.wall = started.elapsed().as_secs_f64();
        (records, timing)
    }

    /// One frame through every phase, with the time of each.
    fn run_frame(
        &self,
        frame: &AgentFrame,
        scratch: Option<&mut Scratch>,
    ) -> (FrameRecord, ChunkTiming) {
        let mut t = ChunkTiming::default();
        let mut clock = Laps::start();
        let mut work = self.prepare(frame);
        t.prepare = clock.lap();
        let last_wave = work.waves.iter().copied().max().unwrap_or(0);
        for wave in 0..=last_wave {
            t.backend += self.ask_wave(std::slice::from_mut(&mut work), wave);
        }
        t.prompts = clock.lap() - t.backend;
        let mut read = self.read_behavior(&work);
        t.reading = clock.lap();
        if let (Some(stage), Some(scratch)) = (self.motion, scratch) {
            plan(stage, frame, &mut read, scratch);
            t.motion = clock.lap();
        }
        let record = finish(work, read);
        t.records = clock.lap();
        t.total = clock.total();
        (record, t)
    }

    /// [`Pipeline::Chunk`]: each phase across the chunk in turn.
    fn run_phases(&self, frames: &[&AgentFrame]) -> (Vec<FrameRecord>, ChunkTiming) {
        let mut timing = ChunkTiming::default();
        let mut clock = Laps::start();
        let mut work: Vec<Work<'_>> = frames.par_iter().map(|f| self.prepare(f)).collect();
        timing.prepare = clock.lap();
        let last_wave = work
            .iter()
            .flat_map(|w| w.waves.iter().copied())
            .max()
            .unwrap_or(0);
        for wave in 0..=last_wave {
            timing.backend += self.ask_wave(&mut work, wave);
        }
        timing.prompts = clock.lap() - timing.backend;
        // Reading the B answers and building the planner's requests is the runner's own
        // work; the motion stage is the onboard planner alone (model and guard).
        let mut read: Vec<Read> = work.par_iter().map(|w| self.read_behavior(w)).collect();
        timing.reading = clock.lap();
        if let Some(stage) = self.motion {
            read.par_iter_mut().zip(&work).for_each_init(
                || self.scratch.lend(|| stage.scratch()),
                |scratch, (r, w)| plan(stage, w.frame, r, scratch.get()),
            );
            timing.motion = clock.lap();
        }
        let records = work
            .into_par_iter()
            .zip(read)
            .map(|(w, r)| finish(w, r))
            .collect();
        timing.records = clock.lap();
        timing.total = clock.total();
        timing.wall = timing.total;
        (records, timing)
    }

    fn prepare<'f>(&self, frame: &'f AgentFrame) -> Work<'f> {
        let graph = QaGraph::build(frame);
        let mode = self.options.context;
        let not_asked = graph.not_asked();
        let mut context = graph.context(frame, mode);
        // P1 + P2 + P3 is every parent the graph gives the behaviour question: no limit.
        if let Some(limit) = self
            .options
            .behavior_context
            .filter(|l| *l != QuestionWise::P3)
        {
            let last = limit.last_stage();
            for (qa, parents) in frame.qas.iter().zip(&mut context) {
                if qa.stage == Stage::Behavior {
                    parents.retain(|&p| frame.qas[p].stage <= last);
                }
            }
        }
        let waves = graph.waves(&context, mode);
        let mut issues: Vec<String> = frame.input_errors.clone();
        issues.extend(graph.issues.into_iter().map(|i| i.message));
        let mut blocked = not_asked.map(|why| (format!("{}: {why}", frame.id()), false));
        let (images, image_records, image_problem) = self.load_images(frame);
        if let Some(problem) = image_problem {
            if self.backend.needs_images() && blocked.is_none() {
                // The file may appear later: a resumed run tries again.
                blocked = Some((problem, true));
            } else {
                issues.push(problem);
            }
        }
        let ego = if self.options.ego_state {
            let answer = ego_answer(frame);
            if answer.is_none() {
                issues.push(format!(
                    "{}: no motion record, so the questions are asked without the ego state",
                    frame.id()
                ));
            }
            answer
        } else {
            None
        };
        let n = frame.qas.len();
        let (by_wave, wave_starts) = wave_buckets(&graph.order, &waves);
        Work {
            frame,
            by_wave,
            wave_starts,
            order: graph.order,
            edges: graph.edges,
            context,
            waves,
            images,
            image_records,
            ego,
            behavior_qa: frame.qas.iter().position(|q| q.stage == Stage::Behavior),
            issues,
            blocked,
            results: vec![None; n],
            not_asked: vec![None; n],
        }
    }

    /// The frame's images (read only for backends that look at them), their records, and
    /// the first problem with them.
    fn load_images(&self, frame: &AgentFrame) -> (Vec<Image>, Vec<ImageRecord>, Option<String>) {
        let mut images = Vec::new();
        let mut records = Vec::new();
        let mut problem = None;
        if frame.images.is_empty() {
            problem = Some(format!(
                "{}: the frame has no image (image_paths)",
                frame.id()
            ));
        }
        for (camera, path) in &frame.images {
            // Absolute (the root is), so that a report or a resume from another folder
            // finds it.
            let file = self.images.resolve(path);
            if !self.backend.needs_images() {
                if problem.is_none() && !self.files.is_file(&file) {
                    problem = Some(format!(
                        "{}: image_paths.{camera}: {} not found",
                        frame.id(),
                        file.display()
                    ));
                }
            } else {
                let loaded = std::fs::read(&file)
                    .map_err(|e| format!("{}: cannot read: {e}", file.display()))
                    .and_then(|b| Image::sniff(camera.clone(), Arc::from(b)));
                match loaded {
                    Ok(img) => images.push(img),
                    Err(e) => {
                        problem.get_or_insert(format!("{}: image_paths.{camera}: {e}", frame.id()));
                    }
                }
            }
            records.push(ImageRecord {
                camera: camera.clone(),
                path: file
                    .into_os_string()
                    .into_string()
                    .unwrap_or_else(|raw| Path::new(&raw).display().to_string()),
            });
        }
        (images, records, problem)
    }

    /// Asks every QA of `wave` across the chunk in one backend call; returns the call's time.
    fn ask_wave(&self, work: &mut [Work<'_>], wave: usize) -> f64 {
        // Prompts are parts that borrow the frame's texts and answers, so no parent's text
        // is copied per child, and gathering a wave is a few pointers per QA: on one
        // thread, as gathering on the rayon pool took longer, even for waves of thousands
        // of QAs (measured, `agent_speed`).
        let plans: Vec<WavePlan<'_>> = work.iter().map(|w| self.wave_plan(w, wave)).collect();
        let asked: usize = plans.iter().map(|p| p.asks.asked.len()).sum();
        let mut queries: Vec<Query<'_>> = Vec::with_capacity(asked);
        // Frame by frame: each frame's queries are a run of known length, which `extend`
        // writes in one go (through `flat_map` it checked the capacity per query).
        for (w, plan) in work.iter().zip(&plans) {
            queries.extend(self.queries(w, plan));
        }
        let mut seconds = 0.0;
        let mut replies = Vec::new();
        if !queries.is_empty() {
            let started = Instant::now();
            replies = self.backend.answer(&queries);
            seconds = started.elapsed().as_secs_f64();
        }
        // A backend that returns too few replies leaves the rest as errors, never shifted.
        replies.resize_with(queries.len(), || {
            Err(BackendError::Permanent(
                "the backend returned no reply".into(),
            ))
        });
        drop(queries);
        let asks: Vec<WaveAsks> = plans.into_iter().map(|p| p.asks).collect();
        let mut replies = replies.into_iter();
        for (w, a) in work.iter_mut().zip(asks) {
            for (qa, _) in a.asked {
                w.results[qa] = replies.next();
            }
            for (qa, why) in a.not_asked {
                w.not_asked[qa] = Some(why);
            }
        }
        seconds
    }

    /// The queries of a frame's share of a wave.
    fn queries<'w>(
        &'w self,
        w: &'w Work<'_>,
        plan: &'w WavePlan<'w>,
    ) -> impl Iterator<Item = Query<'w>> + 'w {
        plan.asks.asked.iter().map(move |(qa, pairs)| {
            let q = &w.frame.qas[*qa];
            Query {
                id: &q.id,
                system: self.options.system.as_deref(),
                prompt: Prompt {
                    context: &plan.pairs[pairs.clone()],
                    question: &q.question,
                },
                images: &w.images,
                truth: Some(&q.truth),
            }
        })
    }

    /// A frame's QAs in `wave`, in answering order, with their context pairs; a QA whose
    /// context parent has no answer is marked not asked instead.
    fn wave_plan<'w>(&self, w: &'w Work<'_>, wave: usize) -> WavePlan<'w> {
        let qas = w.wave(wave);
        let ego = usize::from(w.ego.is_some());
        // QAs with the same parents share one run of pairs (a query borrows a range of
        // them): in `chain` mode every QA of a stage has the previous stage as its context,
        // and gathering it once per QA was most of that mode's prompt time.
        let mut previous: Option<&[usize]> = None;
        let pairs: usize = qas
            .iter()
            .map(|&qa| {
                let parents = w.context[qa].as_slice();
                let fresh = previous != Some(parents);
                previous = Some(parents);
                if fresh {
                    ego + parents.len()
                } else {
                    0
                }
            })
            .sum();
        let mut plan = WavePlan {
            asks: WaveAsks {
                asked: Vec::with_capacity(qas.len()),
                not_asked: Vec::new(),
            },
            pairs: Vec::with_capacity(pairs),
        };
        let mut last: Option<(&[usize], Gathered)> = None;
        for &qa in qas {
            let parents = w.context[qa].as_slice();
            let gathered = match &last {
                Some((same, gathered)) if *same == parents => gathered.clone(),
                _ => {
                    let gathered = self.gather_pairs(w, parents, &mut plan.pairs);
                    last = Some((parents, gathered.clone()));
                    gathered
                }
            };
            match gathered {
                Ok(range) => plan.asks.asked.push((qa, range)),
                Err(p) => plan.asks.not_asked.push((
                    qa,
                    format!("context parent {} has no answer", w.frame.qas[p].id),
                )),
            }
        }
        plan
    }

    /// Appends the context pairs of `parents` (after the ego pair, when the run gives it)
    /// to `pairs` and returns their range, or the first parent without an answer (then
    /// nothing is appended).
    fn gather_pairs<'w>(
        &self,
        w: &'w Work<'_>,
        parents: &[usize],
        pairs: &mut Vec<ContextPair<'w>>,
    ) -> Gathered {
        let frame: &'w AgentFrame = w.frame;
        let from = pairs.len();
        pairs.extend(w.ego.as_deref().map(ego_pair));
        for &p in parents {
            let parent = &frame.qas[p];
            let answer = if self.options.context == ContextMode::Gt {
                Some(&*parent.truth)
            } else {
                answer_of(&w.results, p)
            };
            match answer {
                Some(answer) => pairs.push(ContextPair {
                    question: &parent.question,
                    answer,
                }),
                None => {
                    pairs.truncate(from);
                    return Err(p);
                }
            }
        }
        Ok(from..pairs.len())
    }

    /// The behaviour read from the B answer, and the planner's request built from it and
    /// the frame's motion record (when the run plans and the frame was asked).
    fn read_behavior(&self, w: &Work<'_>) -> Read {
        let frame = w.frame;
        let behavior = w.behavior_qa.map(|qa| {
            let q = &frame.qas[qa];
            let truth = frame
                .motion
                .as_ref()
                .map(|m| m.ego.behavior)
                .or_else(|| behavior::read(&q.question, &q.truth).ok().map(|r| r.0));
            let (predicted, source, error) = match w.answer(qa) {
                Some(a) => match behavior::read(&q.question, a) {
                    Ok((b, s)) => (Some(b), Some(s), None),
                    Err(e) => (None, None, Some(e)),
                },
                None => (None, None, Some("no answer".to_string())),
            };
            BehaviorRecord {
                qa,
                truth,
                predicted,
                source,
                error,
            }
        });
        let mut read = Read {
            behavior,
            request: None,
            motion: None,
            issue: None,
            seconds: 0.0,
        };
        let (Some(stage), Some(m)) = (self.motion, frame.motion.as_ref()) else {
            return read;
        };
        if w.blocked.is_some() {
            return read;
        }
        let commanded = read.behavior.as_ref().and_then(|b| b.predicted);
        match stage.request(m, commanded) {
            Ok(req) => read.request = Some((req, m.ego.future)),
            Err(e) => read.issue = Some(format!("motion: {}: {e:#}", frame.id())),
        }
        read
    }
}

/// Plans the request of `read`, if it has one, with the onboard planner.
fn plan(stage: &MotionStage<'_>, frame: &AgentFrame, read: &mut Read, scratch: &mut Scratch) {
    let Some((req, truth)) = read.request.take() else {
        return;
    };
    let started = Instant::now();
    match stage.run(&req, truth, scratch) {
        Ok(r) => read.motion = Some(r),
        Err(e) => read.issue = Some(format!("motion: {}: {e:#}", frame.id())),
    }
    read.seconds = started.elapsed().as_secs_f64();
}

/// The QAs of `order` grouped by wave (stable: answering order within a wave), and where
/// each wave starts (one entry more than there are waves).
fn wave_buckets(order: &[usize], waves: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let last = order.iter().map(|&q| waves[q]).max().map_or(0, |w| w + 1);
    let mut starts = vec![0usize; last + 1];
    for &q in order {
        starts[waves[q] + 1] += 1;
    }
    for k in 1..starts.len() {
        starts[k] += starts[k - 1];
    }
    let mut fill = starts.clone();
    let mut by_wave = vec![0usize; order.len()];
    for &q in order {
        by_wave[fill[waves[q]]] = q;
        fill[waves[q]] += 1;
    }
    (by_wave, starts)
}

/// The graph's answering order with the QAs it could not order (a cycle) appended.
fn complete_order(order: Vec<usize>, frame: &AgentFrame) -> Vec<usize> {
    let mut out = order;
    if out.len() < frame.qas.len() {
        let mut rest: Vec<usize> = (0..frame.qas.len()).filter(|q| !out.contains(q)).collect();
        rest.sort_by_key(|&q| (frame.qas[q].stage, frame.qas[q].index));
        out.extend(rest);
    }
    out
}

/// Consecutive phases timed with one clock reading between each two.
struct Laps {
    start: Instant,
    last: Instant,
}

impl Laps {
    fn start() -> Laps {
        let now = Instant::now();
        Laps {
            start: now,
            last: now,
        }
    }

    /// Seconds since the previous lap (or the start).
    fn lap(&mut self) -> f64 {
        let now = Instant::now();
        let seconds = (now - self.last).as_secs_f64();
        self.last = now;
        seconds
    }

    /// Seconds from the start to the last lap.
    fn total(&self) -> f64 {
        (self.last - self.start).as_secs_f64()
    }
}

/// A planning thread's scratch memory ([`MotionStage::scratch`]).
type Scratch = (Vec<f32>, Vec<u8>);

/// Scratch memory given back by the tasks that used it. Rayon starts a task (and so calls
/// its `map_init`) per split of a chunk, about ten per thread and chunk; allocating and
/// zeroing the arenas there was runner work outside every frame's timing.
#[derive(Default)]
struct ScratchPool(std::sync::Mutex<Vec<Scratch>>);

impl ScratchPool {
    /// Scratch given back earlier, or `new()` when none is free.
    fn lend(&self, new: impl FnOnce() -> Scratch) -> Lease<'_> {
        let free = self.lock().pop();
        Lease {
            pool: self,
            scratch: free.unwrap_or_else(new),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Scratch>> {
        // The pool holds plain buffers: one a panicking task left behind is still usable.
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// Scratch lent by a [`ScratchPool`], given back when dropped.
struct Lease<'p> {
    pool: &'p ScratchPool,
    scratch: Scratch,
}

impl Lease<'_> {
    fn get(&mut self) -> &mut Scratch {
        &mut self.scratch
    }
}

impl Drop for Lease<'_> {
    fn drop(&mut self) {
        self.pool.lock().push(std::mem::take(&mut self.scratch));
    }
}

/// What follows the answers of a frame: the behaviour and the motion.
struct Read {
    behavior: Option<BehaviorRecord>,
    /// The planner's request and the ground-truth future, until planned.
    request: Option<(MotionRequest, Trajectory<HORIZON>)>,
    motion: Option<super::motion::MotionRecord>,
    issue: Option<String>,
    seconds: f64,
}

fn finish(w: Work<'_>, read: Read) -> FrameRecord {
    let frame = w.frame;
    let mut complete = true;
    let mut seconds = StageSeconds {
        motion: read.seconds,
        ..StageSeconds::default()
    };
    let mut tokens = StageTokens::default();
    let mut issues = w.issues;
    issues.extend(read.issue);
    if let Some((why, transient)) = &w.blocked {
        issues.push(why.clone());
        complete &= !transient;
    }
    let mut qas = Vec::with_capacity(frame.qas.len());
    let mut context = w.context;
    for (i, (q, result)) in frame.qas.iter().zip(w.results).enumerate() {
        let stage = Stage::ALL.iter().position(|s| *s == q.stage).unwrap_or(0);
        // Positions become the parents' challenge indices, in the same buffer.
        let mut parents = std::mem::take(&mut context[i]);
        for p in &mut parents {
            *p = frame.qas[*p].index;
        }
        let mut rec = QaRecord {
            id: q.id.clone(),
            stage: q.stage,
            node: q.node,
            question: q.question.clone(),
            truth: q.truth.clone(),
            tags: q.tags.clone(),
            context: parents,
            answer: None,
            error: None,
            seconds: 0.0,
            prompt_tokens: 0,
            completion_tokens: 0,
            cached: false,
        };
        match result {
            Some(Ok(r)) => {
                seconds.qa[stage] += r.seconds;
                tokens.prompt[stage] += r.prompt_tokens;
                tokens.completion[stage] += r.completion_tokens;
                rec.answer = Some(r.text);
                rec.seconds = r.seconds;
                rec.prompt_tokens = r.prompt_tokens;
                rec.completion_tokens = r.completion_tokens;
                rec.cached = r.cached;
            }
            Some(Err(e)) => {
                complete &= !e.is_transient();
                rec.error = Some(QaError {
                    kind: ErrorKind::Backend,
                    transient: e.is_transient(),
                    message: e.to_string(),
                });
            }
            None => {
                let (message, transient) = match (&w.blocked, &w.not_asked[i]) {
                    (Some((why, t)), _) => (why.clone(), *t),
                    (None, Some(why)) => (why.clone(), true),
                    (None, None) => ("not asked".to_string(), true),
                };
                complete &= !transient;
                rec.error = Some(QaError {
                    kind: ErrorKind::NotAsked,
                    message,
                    transient,
                });
            }
        }
        qas.push(rec);
    }
    FrameRecord {
        scene: frame.scene.clone(),
        frame: frame.frame.clone(),
        complete,
        images: w.image_records,
        objects: frame.objects.clone(),
        order: complete_order(w.order, frame),
        qas,
        edges: w.edges,
        behavior: read.behavior,
        motion: read.motion,
        issues,
        seconds,
        tokens,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scratch_is_lent_again_once_given_back() {
        let pool = ScratchPool::default();
        let new = || (vec![0.0f32; 8], vec![0u8; 4]);
        let (first, second) = {
            let mut a = pool.lend(new);
            let mut b = pool.lend(new);
            // Two tasks at a time hold two buffers.
            assert_ne!(a.get().0.as_ptr(), b.get().0.as_ptr());
            (a.get().0.as_ptr(), b.get().0.as_ptr())
        };
        let mut again = pool.lend(|| panic!("a free buffer was there"));
        let p = again.get().0.as_ptr();
        assert!(p == first || p == second);
        assert_eq!(again.get().0.len(), 8);
        assert_eq!(pool.lock().len(), 1);
    }
}
