//! The whole way from a model file's text to its generated module, on one thread or several.
//!
//! The expression arena is per thread, so a thread cannot use another's expressions: each thread
//! parses and derives the model itself (about 1.2 M instructions for the pendulum) and then takes
//! pieces of the module ([`Piece::ALL`], most expensive first) until none is left. The pieces
//! come back as formatted text and are joined in module order; the engine's canonical order is
//! structural, not by arena position, so the bytes do not depend on which thread made which
//! piece. With the Jacobian of the internal dynamics a piece of its own (about half of the work
//! after the derivation), the busier of two threads executed 68% of the instructions of one for
//! the pendulum (5.9 M of 8.7 M, when a call took 8.7 M; it takes 6.6 M now).
//!
//! On the 2-vCPU VM a thread spawned for a call started 0.4-0.7 ms after it (sometimes 3-4 ms:
//! it queued behind the caller). So the other threads are helpers that each serve one call: a
//! helper, once it has reported its share, spawns its successor, which waits on a channel
//! ([`STANDBY`]) with a pristine arena, and ends, its arena and the engine's thread-local caches
//! with it. A call hands a share to the waiting helper, which starts at once; only a process's
//! first call, or one that finds the helper taken by a concurrent call, spawns one, whose job is
//! waiting when it starts (measured under load: a median 0.09 ms after the call instead of
//! 2.2 ms). Two threads pay in the best case only: on the idle VM the pendulum took 1.04 ms on two
//! threads against 1.56 ms on one (best of 300), but the criterion means were 2.48 ms against
//! 1.80 ms (at 6.6 M instructions a call: 1.88 ms against 1.71 ms), as each of two busy threads runs far slower there than one alone does (traced: the
//! shares' pieces took 1.3-4 times their one-thread time) and a helper that the host deschedules
//! holds up the call. A failed share stops the others taking pieces, and a call returns only once
//! every helper has reported.

use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex, PoisonError};

use crate::Error;
use crate::derive::Equations;
use crate::generate::{Generated, Piece, PieceText, assemble, emit_piece};

/// Parses, checks, derives and emits the model in the file at `path`, on this thread;
/// `display_path` is what the generated header calls it (a path relative to the repository root,
/// so the output does not depend on where the repository is checked out).
///
/// One thread, because the build script runs while cargo compiles other crates on every core: a
/// helper there competes with rustc, and one that is descheduled holds up the caller, which waits
/// for its pieces. On the 2-vCPU VM kept busy by other jobs, the build script's six models took
/// 20 ms in a fresh process on one thread and 28 ms on two (best of 15), although the busier of
/// two threads executes 62% of the instructions of one.
pub fn generate_from_file(path: &std::path::Path, display_path: &str) -> Result<Generated, Error> {
    let source = std::fs::read_to_string(path).map_err(|e| {
        model_dsl::ModelError::plain(format!("cannot read {}: {e}", path.display()))
    })?;
    generate_from_source(&source, display_path, 1)
}

/// Parses, checks, derives and emits the model whose file text is `text` on up to `threads`
/// threads (this one among them); `display_path` names the file in diagnostics and in the header.
/// The result is the same, byte for byte, for every thread count, and so is the error: this
/// thread's own, or else the first helper's; a panic on any thread resumes on this one.
pub fn generate_from_source(
    text: &str,
    display_path: &str,
    threads: usize,
) -> Result<Generated, Error> {
    let call = Arc::new(Call {
        text: text.to_owned(),
        display_path: display_path.to_owned(),
        next: AtomicUsize::new(0),
        made: Mutex::new(Vec::with_capacity(Piece::ALL.len())),
    });
    // A helper that could not be started takes no piece: this thread makes the rest.
    let helpers: Vec<Receiver<Share>> = (1..threads.clamp(1, Piece::ALL.len()))
        .filter_map(|_| start_helper(&call))
        .collect();
    let mine = share(&call);
    let theirs = helpers.into_iter().map(|helper| {
        helper
            .recv()
            .unwrap_or_else(|_| unreachable!("a helper reports before it drops its channel"))
    });
    // Every helper has reported before the outcome is decided, a panic's included.
    let shares: Vec<Share> = std::iter::once(mine).chain(theirs).collect();
    let name = outcome(shares)?;
    let pieces = std::mem::take(&mut *call.made.lock().unwrap_or_else(PoisonError::into_inner));
    Ok(assemble(
        name.as_deref().unwrap_or_default(),
        display_path,
        pieces,
    ))
}

/// The outcome of a call from its shares, this thread's first: a panic on any thread resumes on
/// this one, else the first error is the call's, else the name is that of whichever thread
/// derived the model.
fn outcome(shares: Vec<Share>) -> Result<Option<String>, Error> {
    let mut name = None;
    let mut failure = None;
    for share in shares {
        match share {
            Err(panic) => panic::resume_unwind(panic),
            Ok(Err(e)) => failure = failure.or(Some(e)),
            Ok(Ok(made_name)) => name = name.or(made_name),
        }
    }
    failure.map_or(Ok(name), Err)
}

/// What the threads of one call share: the model file, the next piece to take, the pieces made.
struct Call {
    text: String,
    display_path: String,
    next: AtomicUsize,
    made: Mutex<Vec<PieceText>>,
}

/// How one thread's share ended: the model's name (`None` if the others took every piece before
/// this thread looked), a model error, or a panic.
type Share = std::thread::Result<Result<Option<String>, Error>>;

/// A helper's work: its call, and where to report.
struct Job {
    call: Arc<Call>,
    report: Sender<Share>,
}

/// The helper waiting for a job, with a pristine arena: none until a process's first helper has
/// reported, and none while a call uses it and its successor is not yet spawned.
static STANDBY: Mutex<Option<Sender<Job>>> = Mutex::new(None);

/// Hands a share of `call` to the waiting helper, or to a new one if none is waiting, and returns
/// where its report will come; `None` if no thread could be started.
fn start_helper(call: &Arc<Call>) -> Option<Receiver<Share>> {
    let (report, outcome) = mpsc::channel();
    let job = Job {
        call: Arc::clone(call),
        report,
    };
    let waiting = STANDBY
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .take();
    let unsent = match waiting {
        Some(helper) => helper.send(job).err().map(|unsent| unsent.0),
        None => Some(job),
    };
    if let Some(job) = unsent {
        let (jobs, waiting) = mpsc::channel();
        // The receiver is alive: the job waits in the channel until the thread starts.
        jobs.send(job).ok()?;
        if !spawn_helper(waiting) {
            return None;
        }
    }
    Some(outcome)
}

/// Starts a helper thread that serves one job from `jobs`; `false` if the system refused a thread.
fn spawn_helper(jobs: Receiver<Job>) -> bool {
    std::thread::Builder::new()
        .name("upright-codegen".into())
        .spawn(move || serve(jobs))
        .is_ok()
}

/// A helper's whole life: one job, its report, a successor left waiting if there is none, the end.
fn serve(jobs: Receiver<Job>) {
    // No job comes only if the sender is gone, which nothing does while this thread waits.
    let Ok(Job { call, report }) = jobs.recv() else {
        return;
    };
    // The caller waits for the report unless it is gone itself, and then nobody needs it.
    let _ = report.send(share(&call));
    // Spawned under the lock, so that helpers finishing together leave one successor.
    let mut standby = STANDBY.lock().unwrap_or_else(PoisonError::into_inner);
    if standby.is_none() {
        let (jobs, waiting) = mpsc::channel();
        if spawn_helper(waiting) {
            *standby = Some(jobs);
        }
    }
}

/// One thread's share of `call`, panics caught; a share that fails stops the others taking pieces,
/// since the call fails whatever they make.
fn share(call: &Call) -> Share {
    let outcome = panic::catch_unwind(AssertUnwindSafe(|| work(call)));
    if !matches!(outcome, Ok(Ok(_))) {
        call.next.store(Piece::ALL.len(), Ordering::Relaxed);
    }
    outcome
}

/// Parses and derives, then emits pieces until none is left. Returns the model's name, or `None`
/// if the other threads took every piece before this one looked.
fn work(call: &Call) -> Result<Option<String>, Error> {
    let mut eq: Option<Equations> = None;
    loop {
        let Some(&piece) = Piece::ALL.get(call.next.fetch_add(1, Ordering::Relaxed)) else {
            return Ok(eq.map(|e| e.model.name));
        };
        let eq = match &mut eq {
            Some(eq) => eq,
            slot => {
                let model = model_dsl::parse_model(&call.text, &call.display_path)?;
                slot.insert(Equations::derive(&model)?)
            }
        };
        let piece = emit_piece(eq, &call.display_path, piece);
        call.made
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push(piece);
    }
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, Instant};

    use super::*;

    const CART_POLE: &str = include_str!("../../model-dsl/models/cart_pole.model");

    fn failure(message: &str) -> Share {
        Ok(Err(model_dsl::ModelError::plain(message).into()))
    }

    /// Held by the tests that use the process's one [`STANDBY`]: one of them waits for it to be
    /// filled, which another's calls could keep emptying.
    static STANDBY_TESTS: Mutex<()> = Mutex::new(());

    #[test]
    fn every_helper_leaves_a_successor_standing_by_and_the_bytes_do_not_change() {
        let _alone = STANDBY_TESTS.lock().unwrap_or_else(PoisonError::into_inner);
        let one = generate_from_source(CART_POLE, "cart_pole.model", 1).unwrap();
        for threads in [2, 2, 3, 2] {
            let many = generate_from_source(CART_POLE, "cart_pole.model", threads).unwrap();
            assert_eq!(one.code, many.code, "{threads} threads");
            // The successor is spawned after the helper reports: give it the time to start.
            let deadline = Instant::now() + Duration::from_secs(30);
            while STANDBY.lock().unwrap().is_none() {
                assert!(Instant::now() < deadline, "no helper stands by");
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }

    #[test]
    fn concurrent_calls_share_the_standby_and_give_the_same_bytes() {
        let _alone = STANDBY_TESTS.lock().unwrap_or_else(PoisonError::into_inner);
        let one = generate_from_source(CART_POLE, "cart_pole.model", 1).unwrap();
        std::thread::scope(|scope| {
            for threads in [2, 2, 3, 2] {
                let one = &one;
                scope.spawn(move || {
                    for _ in 0..3 {
                        let many =
                            generate_from_source(CART_POLE, "cart_pole.model", threads).unwrap();
                        assert_eq!(one.code, many.code, "{threads} threads");
                    }
                });
            }
        });
    }

    #[test]
    fn a_failed_share_stops_the_others_taking_pieces() {
        let call = Call {
            text: CART_POLE.replace("sin(theta)", "sinn(theta)"),
            display_path: "broken.model".into(),
            next: AtomicUsize::new(0),
            made: Mutex::new(Vec::new()),
        };
        let e = match share(&call) {
            Ok(Err(e)) => e.to_string(),
            _ => panic!("expected a model error"),
        };
        assert!(e.starts_with("broken.model:"), "{e}");
        assert!(call.next.load(Ordering::Relaxed) >= Piece::ALL.len());
        assert!(matches!(share(&call), Ok(Ok(None))));
    }

    #[test]
    fn a_panic_comes_first_then_this_threads_error_then_a_helpers() {
        let name = |shares| outcome(shares).map_err(|e| e.to_string());
        let derived = || Ok(Ok(Some("m".to_string())));
        assert_eq!(
            name(vec![Ok(Ok(None)), derived()]).unwrap(),
            Some("m".into())
        );
        assert_eq!(
            name(vec![derived(), failure("theirs")]).unwrap_err(),
            "theirs"
        );
        assert_eq!(
            name(vec![failure("mine"), failure("theirs")]).unwrap_err(),
            "mine"
        );
        let panicked = panic::catch_unwind(|| {
            outcome(vec![failure("mine"), Err(Box::new("a helper's panic"))])
        })
        .unwrap_err();
        assert_eq!(panicked.downcast_ref::<&str>(), Some(&"a helper's panic"));
    }
}
