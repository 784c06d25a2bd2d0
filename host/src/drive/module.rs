//! The motion module the closed loop asks every step: the core runtime in this process
//! (`inline`), or a served module over the link (the simulated target or the firmware
//! under QEMU, one process per route). All of them read the same link request, so the
//! same world gives the same plan bits whichever module answers.

use crate::onboard::client::{fallback_trajectory, LinkCounts};
use crate::onboard::spawn::{Served, Target};
use anyhow::Result;
use drivelm_core::geom::Vec2;
use drivelm_core::link::{LinkRequest, ModuleConfig};
use drivelm_core::motion::guard::GuardFlags;
use drivelm_core::motion::{Arena, MotionPlanner};
use drivelm_core::{Trajectory, HORIZON};
use std::time::Duration;

/// Which module plans.
#[derive(Clone, Copy)]
pub enum Module<'a> {
    /// The core runtime in this process.
    Inline(&'a MotionPlanner<'a>),
    /// A served module, started once per route.
    Served(&'a Target, Duration),
}

/// What one step's request came back as.
pub struct Step {
    /// The trajectory to drive.
    pub drive: Trajectory<HORIZON>,
    /// The guard's flags (0 for a fallback).
    pub flags: GuardFlags,
    /// Whether this is the host's braking fallback (no plan came).
    pub fallback: bool,
}

/// A route's connection to its module.
pub enum Session<'a> {
    /// In process, with its arena.
    Inline {
        /// The planner.
        planner: &'a MotionPlanner<'a>,
        /// Arena floats.
        floats: Vec<f32>,
        /// Arena bytes.
        bytes: Vec<u8>,
        /// Drive the guard's plan (else the model's own).
        guard: bool,
        /// Requests, plans, and refusals (as module errors).
        counts: LinkCounts,
    },
    /// Over the link.
    Served(Box<Served>),
}

impl<'a> Session<'a> {
    /// Opens a session with `module` (a served one is configured with `lock`, the
    /// behaviour lock); `name` tells a served module's socket apart.
    pub fn open(module: Module<'a>, name: &str, guard: bool, lock: bool) -> Result<Session<'a>> {
        Ok(match module {
            Module::Inline(planner) => {
                let (fl, bl) = planner.model().arena_len();
                Session::Inline {
                    planner,
                    floats: vec![0.0; fl],
                    bytes: vec![0; bl],
                    guard,
                    counts: LinkCounts::default(),
                }
            }
            Module::Served(target, timeout) => {
                // The lock is the served module's own setting; the inline planner has it built in.
                let config = ModuleConfig {
                    behavior_lock: lock,
                };
                Session::Served(Box::new(target.start(name, timeout, config)?))
            }
        })
    }

    /// Plans `request`; a request that gets no plan is driven as the host's braking
    /// fallback along `last` (the previous plan).
    pub fn plan(&mut self, request: &LinkRequest, last: Option<&Trajectory<HORIZON>>) -> Step {
        let planned = match self {
            Session::Inline {
                planner,
                floats,
                bytes,
                guard,
                counts,
            } => {
                let plan = request
                    .motion_request()
                    .ok()
                    .and_then(|r| planner.plan(&r, &mut Arena::new(floats, bytes)).ok());
                counts.requests += 1;
                match plan {
                    Some(_) => counts.planned += 1,
                    None => counts.module_errors += 1,
                }
                plan.map(|p| {
                    let drive = if *guard {
                        p.trajectory
                    } else {
                        p.model_trajectory
                    };
                    (drive, p.flags)
                })
            }
            Session::Served(served) => served.client.plan(request.clone()).ok().and_then(|r| {
                let pts = r.waypoints.map(|[x, y]| Vec2::new(x, y));
                Trajectory::new(pts).ok().map(|t| (t, GuardFlags(r.flags)))
            }),
        };
        match planned {
            Some((drive, flags)) => Step {
                drive,
                flags,
                fallback: false,
            },
            None => Step {
                drive: fallback_trajectory(request, last),
                flags: GuardFlags(0),
                fallback: true,
            },
        }
    }

    /// The link's counts (the inline planner's refusals count as module errors).
    pub fn counts(&self) -> LinkCounts {
        match self {
            Session::Inline { counts, .. } => *counts,
            Session::Served(s) => s.client.counts(),
        }
    }
}
