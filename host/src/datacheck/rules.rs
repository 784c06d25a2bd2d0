//! The consistency rules: pairs of answers of one key frame that must not disagree. Each
//! rule counts the frames or objects it could check and the contradictions it found.

use super::claims::{
    action, actions, ego_standing, has_any, heading, motion, no_brake, yes, Action, FrameClaims,
    Heading, ObjectClaims,
};

/// One rule.
pub struct Rule {
    /// Short name, as the report and tests refer to it.
    pub name: &'static str,
    /// The contradiction it finds, in a line.
    pub description: &'static str,
    /// Appends one outcome per item checked: `Some(detail)` for a contradiction.
    pub check: fn(&FrameClaims<'_>, &mut Vec<Option<String>>),
}

/// Runs `f` on each object that has both answers, recording a contradiction when it
/// returns true.
fn per_object<'a>(
    c: &FrameClaims<'a>,
    out: &mut Vec<Option<String>>,
    first: impl Fn(&ObjectClaims<'a>) -> Option<&'a str>,
    second: impl Fn(&ObjectClaims<'a>) -> Option<&'a str>,
    contradicts: impl Fn(&str, &str) -> bool,
) {
    for o in &c.objects {
        if let (Some(a), Some(b)) = (first(o), second(o)) {
            out.push(contradicts(a, b).then(|| format!("{}: `{a}` / `{b}`", o.tag)));
        }
    }
}

fn opposite_motion(a: &str, b: &str) -> bool {
    matches!((motion(a), motion(b)), (Some(x), Some(y)) if x != y)
}

fn red_light_stop(c: &FrameClaims<'_>) -> bool {
    let red = c.light_state.is_some_and(|s| s.contains("red"));
    red && c.light_action.and_then(action) == Some(Action::Stop)
}

/// Every rule, in the order of the report.
pub const RULES: &[Rule] = &[
    Rule {
        name: "position-vs-moving",
        description: "(4,0) says the object drives / stands while (4,2) says the opposite",
        check: |c, out| per_object(c, out, |o| o.position, |o| o.moving, opposite_motion),
    },
    Rule {
        name: "notice-vs-action",
        description: "(0,1) and (4,7) give different actions for the same object",
        check: |c, out| {
            per_object(c, out, |o| o.notice, |o| o.action, |a, b| {
                matches!((action(a), action(b)), (Some(x), Some(y)) if x != y)
            })
        },
    },
    Rule {
        name: "status-vs-moving",
        description: "(4,4) moving status disagrees with (4,2)",
        check: |c, out| per_object(c, out, |o| o.status, |o| o.moving, opposite_motion),
    },
    Rule {
        name: "status-turn-vs-heading",
        description: "(4,4) says the object turns while (4,1) gives another heading",
        check: |c, out| {
            per_object(
                c,
                out,
                |o| o.status.filter(|s| matches!(heading(s), Some(Heading::Left | Heading::Right))),
                |o| o.heading,
                |a, b| matches!((heading(a), heading(b)), (Some(x), Some(y)) if x != y),
            )
        },
    },
    Rule {
        name: "front-vs-elsewhere",
        description: "(4,3) puts the object right to the front while (4,0) puts it on another road, in a junction or in the opposite direction",
        check: |c, out| {
            per_object(
                c,
                out,
                |o| o.crossing.filter(|a| a.contains("right to the front")),
                |o| o.position,
                |_, pos| has_any(pos, &["opposite direction", "different road", "another road", "side of the junction", "after the junction", "inside the upcoming junction"]),
            )
        },
    },
    Rule {
        name: "no-brake-vs-safe-slow",
        description: "(6,0) says there is no reason to brake while (6,1)'s safe actions slow down or stop",
        check: |c, out| {
            if let (Some(b), Some(s)) = (c.brake, c.safe) {
                let slows = actions(s).iter().any(|a| matches!(a, Action::Stop | Action::Slow));
                out.push((no_brake(b) && slows).then(|| format!("`{b}` / `{s}`")));
            }
        },
    },
    Rule {
        name: "brake-vs-safe-accelerate",
        description: "(6,0) says brake or stop while (6,1) says accelerate",
        check: |c, out| {
            if let (Some(b), Some(s)) = (c.brake, c.safe) {
                let accelerates = s.to_ascii_lowercase().contains("accelerat");
                out.push((!no_brake(b) && accelerates).then(|| format!("`{b}` / `{s}`")));
            }
        },
    },
    Rule {
        name: "red-light-brake-cause",
        description: "a red light says stop in (2,2), but (6,0) blames the road ahead or sees no reason to brake",
        check: |c, out| {
            if let (true, Some(b)) = (red_light_stop(c), c.brake) {
                let elsewhere = no_brake(b) || b.contains("turn ahead") || b.contains("too fast");
                out.push(elsewhere.then(|| format!("`{b}`")));
            }
        },
    },
    Rule {
        name: "no-brake-while-standing",
        description: "(6,0) says there is no reason to brake while the behaviour is not moving",
        check: |c, out| {
            if let (Some(b), Some(beh)) = (c.brake, c.behavior) {
                out.push((no_brake(b) && ego_standing(beh)).then(|| format!("`{b}` / `{beh}`")));
            }
        },
    },
    Rule {
        name: "standing-vs-safe-go",
        description: "the behaviour is not moving while (6,1)'s safe actions keep going or accelerate",
        check: |c, out| {
            if let (Some(beh), Some(s)) = (c.behavior, c.safe) {
                let goes = actions(s).contains(&Action::Go);
                out.push((ego_standing(beh) && goes).then(|| format!("`{beh}` / `{s}`")));
            }
        },
    },
    Rule {
        name: "light-without-light",
        description: "(2,0) says a traffic light affects the ego, but no light is among the objects and its tags are empty",
        check: |c, out| {
            if let Some((a, tags)) = &c.light_affects {
                out.push((yes(a) && tags.is_empty() && !c.has_light_object).then(|| format!("`{a}`")));
            }
        },
    },
];
