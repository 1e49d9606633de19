//! `rig_head` reports progress often enough for the page's worker (issue #9: a report
//! at least every 0.5 s in the page, whose wasm runs 1.5–3× slower than native code), and
//! a cancel answered from any report stops it at once.
//!
//! The head is the 3k-vertex remesh of the default face (as the page's test makes its
//! heads). The longest steps without a report are the registration's: their cost
//! follows the template (one sparse factorisation of the non-rigid ICP, about 40 ms
//! natively), not the head; the head-sized steps (transfer, cages, weights, coordinates)
//! report per pad, per round, per handle and per hundredth of the points. Stretches are
//! measured in the thread's CPU time (`/proc/thread-self/schedstat`), what a step costs
//! whatever else a loaded machine runs; where that clock is missing, in wall time.

#[path = "common/gaps.rs"]
mod gaps;

use std::time::Duration;

use fatpad_core::register::RegisterStage;
use fatpad_core::rig::BakeStage;
use fatpad_rig::{Flow, Progress, RigError, RigStage};

/// The longest stretch allowed between two reports (or from the start or to the end),
/// native CPU time: 0.5 s in the page over the wasm's 3× at worst is 167 ms of native
/// time; the issue asks 150 ms. Measured on the 3k head with reports inside the frame
/// fit, the transfer and the cage construction: 44–60 ms in release, 80 ms in the test
/// profile (the non-rigid fit's factorisation); before them, 130–134 ms in release (the
/// frame fit's refinement).
const MAX_GAP: Duration = Duration::from_millis(150);

/// The longest stretch allowed as a share of the whole rig's time: what does not depend
/// on the machine's speed or the build profile. Measured: 2.6 % (release), 3.3 % (test
/// profile); 7 % before the reports inside the frame fit, the transfer and the cages.
const MAX_GAP_SHARE: f64 = 0.05;

/// Where to cancel: the report, and how many reports at 0 of the cages came so far.
type Stop = Box<dyn Fn(&Progress, usize) -> bool>;

/// The CPU clock works here (otherwise stretches are wall time).
fn cpu_clock() -> bool {
    gaps::thread_cpu_time() > Duration::ZERO
}

fn length(g: &gaps::Gap) -> Duration {
    if cpu_clock() {
        g.cpu
    } else {
        g.length
    }
}

#[test]
fn progress_is_reported_at_least_every_5_percent_of_the_rig_and_150_ms() {
    let template = gaps::template();
    let head = gaps::remeshed_head(&template, 3000);
    let run = gaps::measure(&template, &head);
    let longest = run.gaps.iter().max_by_key(|g| length(g)).expect("stretches");
    let total = if cpu_clock() { run.total_cpu } else { run.total };
    let share = length(longest).as_secs_f64() / total.as_secs_f64();
    eprintln!(
        "3k head: rig_head {:.2} s wall, {:.2} s CPU, {} reports; longest stretch {:.1} ms {} ({:.1} %: {} -> {})",
        run.total.as_secs_f64(),
        run.total_cpu.as_secs_f64(),
        run.reports,
        length(longest).as_secs_f64() * 1e3,
        if cpu_clock() { "CPU" } else { "wall" },
        100.0 * share,
        gaps::at(longest.from),
        gaps::at(longest.to)
    );
    let what = format!("{} -> {}", gaps::at(longest.from), gaps::at(longest.to));
    assert!(share <= MAX_GAP_SHARE, "{:.1} % of the rig without progress ({what})", 100.0 * share);
    assert!(length(longest) <= MAX_GAP, "a stretch of {:?} without progress ({what})", length(longest));
    // Every stage is heard, in the pipeline's order, each from its start to its end.
    let heard: Vec<f64> = run.gaps.iter().filter_map(|g| g.to).map(|p| p.overall()).collect();
    assert!(heard.windows(2).all(|w| w[0] <= w[1] + 1e-12), "overall progress never goes back");
    assert_eq!(heard.last().copied(), Some(1.0));
}

/// A cancel answered inside each long step: the rig ends with `Cancelled`, hears no
/// report after it, and returns within one stretch.
#[test]
fn a_cancel_answered_inside_any_long_step_stops_the_rig_at_once() {
    let template = gaps::template();
    let head = gaps::remeshed_head(&template, 3000);
    let stops: [(&str, Stop); 5] = [
        (
            "the frame search",
            Box::new(|p, _| p.stage == RigStage::Register(RegisterStage::Frame) && p.done >= 50),
        ),
        (
            "the non-rigid fit",
            Box::new(|p, _| p.stage == RigStage::Register(RegisterStage::NonRigid) && p.done >= 50),
        ),
        ("the transfer", Box::new(|p, _| p.stage == RigStage::Transfer && p.done >= 2 && p.done < p.total)),
        // The second report at 0 of the cages is the first round of the upper cage's build.
        (
            "a cage's construction",
            Box::new(|p, seen| p.stage == RigStage::Bake(BakeStage::Cages) && seen >= 2),
        ),
        (
            "the coordinates",
            Box::new(|p, _| p.stage == RigStage::Bake(BakeStage::Coordinates) && p.done >= 50),
        ),
    ];
    for (what, stop) in &stops {
        let mut cancelled_at = None;
        let mut after = 0usize;
        let mut cages = 0usize;
        let r = fatpad_rig::rig_head(&template, &head.mesh, None, &mut |p| {
            if cancelled_at.is_some() {
                after += 1;
                return Flow::Cancel;
            }
            if p.stage == RigStage::Bake(BakeStage::Cages) && p.done == 0 {
                cages += 1;
            }
            if stop(&p, cages) {
                cancelled_at = Some((gaps::thread_cpu_time(), std::time::Instant::now()));
                Flow::Cancel
            } else {
                Flow::Continue
            }
        });
        let (cpu, wall) = (gaps::thread_cpu_time(), std::time::Instant::now());
        let (cpu0, wall0) = cancelled_at.unwrap_or_else(|| panic!("{what}: the stop was never reached"));
        let took = if cpu_clock() { cpu - cpu0 } else { wall - wall0 };
        eprintln!("cancel in {what}: stopped {:.2} ms later", took.as_secs_f64() * 1e3);
        assert!(matches!(r, Err(RigError::Cancelled)), "{what}: cancelled");
        assert_eq!(after, 0, "{what}: no report after the cancel");
        assert!(took <= MAX_GAP, "{what}: stopped {took:?} after the cancel");
    }
}
