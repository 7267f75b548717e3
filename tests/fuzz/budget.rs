//! The fuzz runner: proptest strategies run for N cases or T seconds,
//! whichever comes first, each case reproducible from (seed, case number).
//!
//! Environment (all optional):
//! - `TANDEM_FUZZ_SECONDS`: time budget per target, s (default
//!   [`DEFAULT_SECONDS`], so a plain `cargo test` stays quick).
//! - `TANDEM_FUZZ_CASES`: case budget per target (default [`DEFAULT_CASES`]).
//! - `TANDEM_FUZZ_SEED`: the run's seed (default: one fixed per target, so a
//!   plain `cargo test` is deterministic; CI passes a fresh one).
//! - `TANDEM_FUZZ_SLOW_CASE_S`: a single case taking longer than this fails
//!   (default [`DEFAULT_SLOW_CASE_S`]): a hostile input must not stall the
//!   code under test either.
//!
//! A failing case (a panic, or a violated property) is shrunk with proptest's
//! value tree, written to `tests/fuzz_regressions/<target>/` (commit it:
//! [`replay`] runs every file there on each `cargo test`) and reported with
//! the seed and case number that replay it. Each target's case count,
//! duration and outcome classes are printed to stderr (`-- --nocapture`) and
//! written to `target/tmp/fuzz-summary/<target>.txt`, which `.ci/run` prints.

use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::fmt::Debug;
use std::panic::{self, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, Once};
use std::time::{Duration, Instant};

/// Time budget per target without `TANDEM_FUZZ_SECONDS`, s.
pub const DEFAULT_SECONDS: f64 = 5.0;
/// Case budget per target without `TANDEM_FUZZ_CASES`.
pub const DEFAULT_CASES: u64 = u64::MAX;
/// A case slower than this fails without `TANDEM_FUZZ_SLOW_CASE_S`, s.
pub const DEFAULT_SLOW_CASE_S: f64 = 10.0;
/// A case running this many times the slow-case limit is taken to hang: the
/// watchdog saves it and ends the test process (a loop cannot be unwound).
const HANG_FACTOR: f64 = 3.0;
/// Shrinking stops after this many steps or this long.
const MAX_SHRINK_STEPS: usize = 4096;
const MAX_SHRINK_S: f64 = 60.0;

/// What a case did, counted in the report (e.g. "parsed", "refused").
pub type Class = &'static str;
/// A case's verdict: its class, or what went wrong.
pub type Verdict = Result<Class, String>;

/// How long and how many cases a target runs, and from which seed.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    pub seconds: f64,
    pub cases: u64,
    pub seed: u64,
    pub slow_case_s: f64,
}

fn env_number<T: std::str::FromStr>(name: &str) -> Option<T> {
    let text = std::env::var(name).ok()?;
    match text.trim().parse() {
        Ok(v) => Some(v),
        Err(_) => panic!("{name}={text:?} is not a number"),
    }
}

impl Budget {
    pub fn from_env(target: &str) -> Budget {
        Budget {
            seconds: env_number("TANDEM_FUZZ_SECONDS").unwrap_or(DEFAULT_SECONDS),
            cases: env_number("TANDEM_FUZZ_CASES").unwrap_or(DEFAULT_CASES),
            seed: env_number("TANDEM_FUZZ_SEED").unwrap_or_else(|| fnv1a(target.as_bytes())),
            slow_case_s: env_number("TANDEM_FUZZ_SLOW_CASE_S").unwrap_or(DEFAULT_SLOW_CASE_S),
        }
    }
}

/// FNV-1a: a stable 64-bit hash (seeds, file names).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// SplitMix64 step: spreads (seed, case) into independent RNG seeds.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The runner of case `case` of a run seeded `seed`.
fn runner_for(seed: u64, case: u64) -> TestRunner {
    let mut bytes = [0u8; 32];
    let mut z = seed ^ splitmix(case);
    for chunk in bytes.chunks_mut(8) {
        z = splitmix(z);
        chunk.copy_from_slice(&z.to_le_bytes());
    }
    TestRunner::new_with_rng(
        Config::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &bytes),
    )
}

thread_local! {
    /// The last panic of this thread while a fuzz case ran (message and place).
    static CAUGHT: RefCell<Option<Option<String>>> = const { RefCell::new(None) };
}

/// Panics inside a case are caught and reported by the runner, not printed
/// by the default hook (shrinking would print hundreds of them).
fn install_quiet_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            let in_case = CAUGHT.with(|c| {
                let mut c = c.borrow_mut();
                match c.as_mut() {
                    Some(slot) => {
                        let msg = info
                            .payload()
                            .downcast_ref::<&str>()
                            .map(|s| s.to_string())
                            .or_else(|| info.payload().downcast_ref::<String>().cloned())
                            .unwrap_or_else(|| "(no message)".to_string());
                        let at = info
                            .location()
                            .map(|l| format!(" at {}:{}", l.file(), l.line()))
                            .unwrap_or_default();
                        *slot = Some(format!("panicked{at}: {msg}"));
                        true
                    }
                    None => false,
                }
            });
            if !in_case {
                default(info);
            }
        }));
    });
}

/// Runs `check` on `value`; a panic becomes an `Err` with its message and place.
pub fn guarded<T: ?Sized>(check: &dyn Fn(&T) -> Verdict, value: &T) -> Verdict {
    install_quiet_hook();
    CAUGHT.with(|c| *c.borrow_mut() = Some(None));
    let result = panic::catch_unwind(AssertUnwindSafe(|| check(value)));
    let caught = CAUGHT.with(|c| c.borrow_mut().take().flatten());
    match result {
        Ok(verdict) => verdict,
        Err(_) => Err(caught.unwrap_or_else(|| "panicked".to_string())),
    }
}

/// What a target did.
#[derive(Debug, Clone)]
pub struct Report {
    pub target: String,
    pub cases: u64,
    pub elapsed: Duration,
    pub seed: u64,
    pub classes: BTreeMap<Class, u64>,
}

impl Report {
    /// How many cases ended in `class`.
    pub fn count(&self, class: Class) -> u64 {
        self.classes.get(class).copied().unwrap_or(0)
    }

    /// The share of cases that ended in `class`, 0..=1.
    pub fn share(&self, class: Class) -> f64 {
        self.count(class) as f64 / self.cases.max(1) as f64
    }

    /// Asserts that at least `min` of the cases ended in `class`: the
    /// generator reaches that part of the code (a broken mutator would not).
    pub fn assert_share_at_least(&self, class: Class, min: f64) {
        assert!(
            self.share(class) >= min,
            "{}: only {:.1} % of {} cases were '{class}' (need {:.1} %): the generator no longer reaches that code; {}",
            self.target,
            100.0 * self.share(class),
            self.cases,
            100.0 * min,
            self.line()
        );
    }

    /// The summary line: case count, duration, seed, classes.
    pub fn line(&self) -> String {
        let classes: Vec<String> = self
            .classes
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        format!(
            "fuzz {}: {} cases in {:.1} s (TANDEM_FUZZ_SEED={}): {}",
            self.target,
            self.cases,
            self.elapsed.as_secs_f64(),
            self.seed,
            classes.join(", ")
        )
    }

    fn publish(&self) {
        eprintln!("{}", self.line());
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-summary");
        if std::fs::create_dir_all(&dir).is_ok() {
            let _ = std::fs::write(dir.join(format!("{}.txt", self.target)), self.line() + "\n");
        }
    }
}

/// Where a target's saved failing inputs live.
pub fn regressions_dir(target: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_regressions")
        .join(target)
}

/// A target's inputs as files: `ext` names the kind, `save` writes one,
/// `load` reads one back.
pub struct Persist<T> {
    pub ext: &'static str,
    pub save: fn(&T) -> Vec<u8>,
    pub load: fn(&[u8]) -> T,
}

impl<T> Clone for Persist<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Persist<T> {}

fn save_failure<T>(target: &str, value: &T, persist: &Persist<T>) -> String {
    let bytes = (persist.save)(value);
    let dir = regressions_dir(target);
    let file = dir.join(format!("{:016x}.{}", fnv1a(&bytes), persist.ext));
    match std::fs::create_dir_all(&dir).and_then(|_| std::fs::write(&file, &bytes)) {
        Ok(()) => file.display().to_string(),
        Err(e) => format!("(not saved: {e})"),
    }
}

/// Shrinks a failing case: the simplest input proptest finds that still fails.
fn shrink<T, V: ValueTree<Value = T>>(
    tree: &mut V,
    check: &dyn Fn(&T) -> Verdict,
    why: String,
) -> (T, String) {
    let started = Instant::now();
    let mut last = (tree.current(), why);
    let mut steps = 0;
    if !tree.simplify() {
        return last;
    }
    while steps < MAX_SHRINK_STEPS && started.elapsed().as_secs_f64() < MAX_SHRINK_S {
        steps += 1;
        let candidate = tree.current();
        let moved = match guarded(check, &candidate) {
            Err(why) => {
                last = (candidate, why);
                tree.simplify()
            }
            Ok(_) => tree.complicate(),
        };
        if !moved {
            break;
        }
    }
    last
}

/// The case being checked, for the watchdog.
struct Current<T> {
    case: u64,
    started: Instant,
    value: T,
}

type Shared<T> = Arc<Mutex<Option<Current<T>>>>;

struct StopOnDrop(Arc<AtomicBool>);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Watches for a case that never returns: saves it, says how to replay
/// it, and exits the process (a loop cannot be unwound).
fn watchdog<T: Debug + Send + 'static>(
    target: String,
    seed: u64,
    hang_s: f64,
    persist: Persist<T>,
    current: Shared<T>,
    done: Arc<AtomicBool>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        while !done.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(200));
            let guard = current.lock().unwrap_or_else(|p| p.into_inner());
            if let Some(c) = guard.as_ref() {
                if c.started.elapsed().as_secs_f64() > hang_s {
                    let file = save_failure(&target, &c.value, &persist);
                    eprintln!(
                        "{target}: case {} has run for over {hang_s} s: it hangs; replay: TANDEM_FUZZ_SEED={seed} TANDEM_FUZZ_CASES={}\ninput: {:?}\nsaved to {file}",
                        c.case,
                        c.case + 1,
                        c.value
                    );
                    std::process::exit(101);
                }
            }
        }
    })
}

/// Runs a target: cases from `strategy` through `check` until the budget is
/// spent. Panics (failing the test) on the first failing case, after
/// shrinking it and saving it as a regression input.
pub fn run<S>(
    target: &str,
    strategy: S,
    check: &dyn Fn(&S::Value) -> Verdict,
    persist: &Persist<S::Value>,
) -> Report
where
    S: Strategy,
    S::Value: Debug + Clone + Send + 'static,
{
    let budget = Budget::from_env(target);
    let current: Shared<S::Value> = Arc::new(Mutex::new(None));
    let done = Arc::new(AtomicBool::new(false));
    let dog = watchdog(
        target.to_string(),
        budget.seed,
        budget.slow_case_s * HANG_FACTOR,
        *persist,
        Arc::clone(&current),
        Arc::clone(&done),
    );
    // The watchdog stops however this function ends (a failing case panics).
    let _stop = StopOnDrop(Arc::clone(&done));
    let started = Instant::now();
    let mut report = Report {
        target: target.to_string(),
        cases: 0,
        elapsed: Duration::ZERO,
        seed: budget.seed,
        classes: BTreeMap::new(),
    };
    for case in 0..budget.cases {
        if started.elapsed().as_secs_f64() >= budget.seconds {
            break;
        }
        let mut runner = runner_for(budget.seed, case);
        let mut tree = match strategy.new_tree(&mut runner) {
            Ok(t) => t,
            Err(e) => panic!("{target}: the strategy failed to generate: {e}"),
        };
        let value = tree.current();
        let case_started = Instant::now();
        *current.lock().unwrap_or_else(|p| p.into_inner()) = Some(Current {
            case,
            started: case_started,
            value: value.clone(),
        });
        let verdict = guarded(check, &value);
        let took_s = case_started.elapsed().as_secs_f64();
        *current.lock().unwrap_or_else(|p| p.into_inner()) = None;
        let replay = format!(
            "TANDEM_FUZZ_SEED={} TANDEM_FUZZ_CASES={}",
            budget.seed,
            case + 1
        );
        match verdict {
            Ok(_) if took_s > budget.slow_case_s => {
                let file = save_failure(target, &value, persist);
                panic!("{target}: case {case} took {took_s:.1} s (limit {} s); replay: {replay}\ninput: {value:?}\nsaved to {file}", budget.slow_case_s);
            }
            Ok(class) => *report.classes.entry(class).or_insert(0) += 1,
            Err(why) => {
                let (minimal, why) = shrink(&mut tree, check, why);
                let file = save_failure(target, &minimal, persist);
                panic!("{target}: case {case} failed: {why}\nreplay: {replay}\nminimal input: {minimal:?}\nsaved to {file}: commit it (the regression test replays it)");
            }
        }
        report.cases += 1;
    }
    done.store(true, Ordering::Relaxed);
    let _ = dog.join();
    report.elapsed = started.elapsed();
    report.publish();
    report
}

/// `n` values of `strategy` from `seed` (fixed-size tests drawing inputs
/// from a target's generator).
pub fn sample<S: Strategy>(strategy: &S, seed: u64, n: u64) -> Vec<S::Value> {
    (0..n)
        .map(
            |case| match strategy.new_tree(&mut runner_for(seed, case)) {
                Ok(tree) => tree.current(),
                Err(e) => panic!("the strategy failed to generate: {e}"),
            },
        )
        .collect()
}

/// Runs `check` on every saved input of `target` (its corpus,
/// `tests/fuzz_regressions/<target>/`), failing on the first that breaks
/// the target's property; returns each input's file name and class, in
/// name order. A corpus that is missing or holds no input fails the
/// replay: a replay of nothing would pass without checking anything.
pub fn replay<T: Debug>(
    target: &str,
    check: &dyn Fn(&T) -> Verdict,
    persist: &Persist<T>,
) -> Vec<(String, Class)> {
    let dir = regressions_dir(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{target}: no corpus to replay at {}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == persist.ext))
        .collect();
    files.sort();
    assert!(
        !files.is_empty(),
        "{target}: no *.{} input in {} to replay",
        persist.ext,
        dir.display()
    );
    files
        .iter()
        .map(|file| {
            let bytes = std::fs::read(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            let value = (persist.load)(&bytes);
            let class = guarded(check, &value)
                .unwrap_or_else(|why| panic!("{}: {why}\ninput: {value:?}", file.display()));
            let name = file
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
            (name, class)
        })
        .collect()
}

/// A saved case of timed byte chunks as text: a first line `HEAD N`, then
/// one line per chunk, `WAIT WHERE HEX` (steps to wait, where the bytes go,
/// the bytes).
pub fn save_timed_chunks<'a>(
    head: &str,
    n: usize,
    chunks: impl Iterator<Item = (u16, &'a str, Vec<u8>)>,
) -> Vec<u8> {
    let mut text = format!("{head} {n}\n");
    for (wait, to, bytes) in chunks {
        text += &format!("{wait} {to} {}\n", to_hex(&bytes));
    }
    text.into_bytes()
}

/// What [`save_timed_chunks`] wrote: N, then each chunk's wait, where and
/// bytes.
pub fn load_timed_chunks(bytes: &[u8], head: &str) -> (usize, Vec<(u16, String, Vec<u8>)>) {
    let text = String::from_utf8_lossy(bytes);
    let mut lines = text.lines();
    let n = lines
        .next()
        .and_then(|l| l.strip_prefix(head))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("first line: {head} N"));
    let chunks = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let parts: Vec<&str> = l.split_whitespace().collect();
            (
                parts[0].parse().expect("steps to wait"),
                parts.get(1).copied().unwrap_or("").to_string(),
                from_hex(parts.get(2).copied().unwrap_or("")),
            )
        })
        .collect();
    (n, chunks)
}

/// Hex text of bytes (saved byte inputs stay readable in a diff).
pub fn to_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Bytes of hex text; whitespace is ignored.
pub fn from_hex(text: &str) -> Vec<u8> {
    let digits: Vec<u8> = text.bytes().filter(|b| !b.is_ascii_whitespace()).collect();
    digits
        .chunks(2)
        .map(|pair| {
            let s = std::str::from_utf8(pair).unwrap_or("00");
            u8::from_str_radix(s, 16).unwrap_or_else(|_| panic!("not hex: {s:?}"))
        })
        .collect()
}
