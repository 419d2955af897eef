//! Operator tasks: their parameters, the checks the delegator makes before accepting them, and
//! their decomposition into basic motions by one schema per task kind.

use sabir_config::MotionConfig;
use sabir_protocol::MotionKind;
use sabir_robot::kinematics::{Kinematics, KinematicsError, Pose, axis_of};

/// A high-level task an operator submits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// Insert the needle: ready point, align, approach, insert, hold, retract, (return home).
    Insert(InsertTask),
    /// Move the tip to a pose.
    Move(Pose),
    /// Return to the home pose.
    Home,
}

impl Task {
    /// The action code published as software state (0 is idle).
    pub fn action_code(&self) -> u32 {
        match self {
            Task::Insert(_) => 1,
            Task::Move(_) => 2,
            Task::Home => 3,
        }
    }
}

/// Parameters of an insert task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InsertTask {
    /// Where the needle enters the tissue surface, mm.
    pub entry: [f64; 3],
    /// Needle axis yaw, rad.
    pub yaw: f64,
    /// Needle axis pitch, rad.
    pub pitch: f64,
    /// Insertion depth past the entry point, mm.
    pub depth: f64,
}

/// Why a task was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// A parameter is NaN or infinite.
    #[error("parameter `{0}` is not a finite number")]
    NotFinite(&'static str),
    /// The depth is outside the configured range.
    #[error("depth {depth} mm is outside [{min}, {max}] mm")]
    DepthOutOfRange {
        /// Requested depth.
        depth: f64,
        /// Least depth.
        min: f64,
        /// Greatest depth.
        max: f64,
    },
    /// A pose the task passes through is outside the workspace or unreachable.
    #[error("the {waypoint} is not reachable: {reason}")]
    Unreachable {
        /// Which waypoint.
        waypoint: &'static str,
        /// Why.
        reason: KinematicsError,
    },
    /// Another task is running.
    #[error("another task is running")]
    Busy,
    /// The delegator is halted; an operator must acknowledge first.
    #[error(
        "motion is halted; acknowledge first: `ack --abort` clears it, `--resume` continues a task, `--retract` pulls the needle out"
    )]
    Halted,
    /// The monitor's heartbeat is missing (dead-man).
    #[error(
        "no heartbeat from the monitor, or it is not armed (stale input, overload, unknown data): motion is not allowed"
    )]
    NoMonitor,
    /// An alarm at the halt severity is still raised.
    #[error(
        "alarm #{0} is still raised: no new motion until the monitor clears it (`controller status` shows it)"
    )]
    AlarmRaised(u64),
    /// More alarms were raised than the delegator remembers; not all were cleared.
    #[error("alarms the monitor raised are not all cleared: no new motion")]
    AlarmsRaised,
    /// Alarms the replaced monitor raised still count (see [`crate::raised`]).
    #[error(
        "the replaced monitor's alarms still count: no new motion until the new one vouches {} s with no alarm of its own",
        crate::raised::INHERITED_CLEAR_S
    )]
    InheritedAlarms,
}

/// One basic motion of a task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Which basic motion.
    pub kind: MotionKind,
    /// Where it ends.
    pub end: Pose,
    /// Tip speed limit, mm/s.
    pub speed: f64,
    /// Least duration (holds), s.
    pub min_duration: f64,
}

/// A validated task and its decomposition.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskPlan {
    /// The task.
    pub task: Task,
    /// Its basic motions, in order.
    pub steps: Vec<Step>,
    /// Target pose (the insertion end point, or the move target).
    pub target: Pose,
    /// Pose where the task started.
    pub start: Pose,
    /// Pose where the task ends.
    pub end: Pose,
    /// Pose where insertion begins (the entry point with the insertion axis); the target for
    /// tasks without insertion.
    pub insertion: Pose,
    /// Insert distance from the ready point, mm (0 without insertion).
    pub insert_distance: f64,
    /// The ready point of an insert task (where a retraction goes).
    pub ready: Option<Pose>,
}

fn finite(name: &'static str, v: f64) -> Result<(), Refusal> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Refusal::NotFinite(name))
    }
}

fn point_along(p: [f64; 3], yaw: f64, pitch: f64, s: f64) -> Pose {
    let d = axis_of(yaw, pitch);
    [p[0] + s * d.x, p[1] + s * d.y, p[2] + s * d.z, yaw, pitch]
}

/// A plan of one motion that pulls a needle `depth` mm in tissue out along its own axis, from
/// `current` to the approach gap before the surface (the orientation kept): the only motion
/// that cannot drag a needle in tissue sideways. Used after a restart and ahead of any task
/// that starts with the needle in tissue.
pub fn retract_from_tissue(current: &Pose, depth: f64, motion: &MotionConfig) -> TaskPlan {
    let out = point_along(
        [current[0], current[1], current[2]],
        current[3],
        current[4],
        -(depth + motion.approach_gap),
    );
    TaskPlan {
        task: Task::Move(out),
        steps: vec![Step {
            kind: MotionKind::Retract,
            end: out,
            speed: motion.retract_speed,
            min_duration: 0.0,
        }],
        target: out,
        start: *current,
        end: out,
        insertion: out,
        insert_distance: 0.0,
        ready: None,
    }
}

/// Validates `task` and decomposes it, starting from `current` (the reference pose now). With
/// `check_workspace` off (a fault injection), targets are not checked at all.
pub fn plan(
    task: &Task,
    current: &Pose,
    kinematics: &Kinematics,
    motion: &MotionConfig,
    check_workspace: bool,
) -> Result<TaskPlan, Refusal> {
    let home = kinematics.home_pose().unwrap_or(*current);
    let reachable = |waypoint: &'static str, pose: &Pose| -> Result<(), Refusal> {
        if check_workspace {
            kinematics
                .workspace_inverse(pose)
                .map(|_| ())
                .map_err(|reason| Refusal::Unreachable { waypoint, reason })
        } else {
            Ok(())
        }
    };
    match task {
        Task::Insert(t) => {
            for (name, v) in [
                ("entry x", t.entry[0]),
                ("entry y", t.entry[1]),
                ("entry z", t.entry[2]),
                ("yaw", t.yaw),
                ("pitch", t.pitch),
                ("depth", t.depth),
            ] {
                finite(name, v)?;
            }
            if t.depth < motion.min_depth || t.depth > motion.max_depth {
                return Err(Refusal::DepthOutOfRange {
                    depth: t.depth,
                    min: motion.min_depth,
                    max: motion.max_depth,
                });
            }
            let ready = point_along(t.entry, t.yaw, t.pitch, -motion.ready_offset);
            let approach = point_along(t.entry, t.yaw, t.pitch, -motion.approach_gap);
            let target = point_along(t.entry, t.yaw, t.pitch, t.depth);
            let ready_unaligned = [ready[0], ready[1], ready[2], current[3], current[4]];
            reachable("ready point", &ready_unaligned)?;
            reachable("ready point (aligned)", &ready)?;
            reachable("approach point", &approach)?;
            reachable("insertion target", &target)?;
            let mut steps = vec![
                Step {
                    kind: MotionKind::Ready,
                    end: ready_unaligned,
                    speed: motion.free_speed,
                    min_duration: 0.0,
                },
                Step {
                    kind: MotionKind::Align,
                    end: ready,
                    speed: motion.free_speed,
                    min_duration: 0.0,
                },
                Step {
                    kind: MotionKind::Approach,
                    end: approach,
                    speed: motion.approach_speed,
                    min_duration: 0.0,
                },
                Step {
                    kind: MotionKind::Insert,
                    end: target,
                    speed: motion.insert_speed,
                    min_duration: 0.0,
                },
                Step {
                    kind: MotionKind::Hold,
                    end: target,
                    speed: motion.insert_speed,
                    min_duration: motion.hold_s,
                },
                Step {
                    kind: MotionKind::Retract,
                    end: ready,
                    speed: motion.retract_speed,
                    min_duration: 0.0,
                },
            ];
            let end = if motion.return_home {
                steps.push(Step {
                    kind: MotionKind::Home,
                    end: home,
                    speed: motion.free_speed,
                    min_duration: 0.0,
                });
                home
            } else {
                ready
            };
            Ok(TaskPlan {
                task: *task,
                steps,
                target,
                start: *current,
                end,
                insertion: point_along(t.entry, t.yaw, t.pitch, 0.0),
                insert_distance: motion.ready_offset + t.depth,
                ready: Some(ready),
            })
        }
        Task::Move(pose) => {
            for (i, v) in pose.iter().enumerate() {
                finite(["x", "y", "z", "yaw", "pitch"][i], *v)?;
            }
            reachable("target pose", pose)?;
            Ok(TaskPlan {
                task: *task,
                steps: vec![Step {
                    kind: MotionKind::Move,
                    end: *pose,
                    speed: motion.free_speed,
                    min_duration: 0.0,
                }],
                target: *pose,
                start: *current,
                end: *pose,
                insertion: *pose,
                insert_distance: 0.0,
                ready: None,
            })
        }
        Task::Home => Ok(TaskPlan {
            task: *task,
            steps: vec![Step {
                kind: MotionKind::Home,
                end: home,
                speed: motion.free_speed,
                min_duration: 0.0,
            }],
            target: home,
            start: *current,
            end: home,
            insertion: home,
            insert_distance: 0.0,
            ready: None,
        }),
    }
}
