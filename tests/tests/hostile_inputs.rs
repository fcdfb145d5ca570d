//! The hostile-input corpus (docs/robustness.md §Corpus): bad inputs of every kind the robustness
//! review found, run through the `omrl` program itself (built by this crate as `omrl-under-test`),
//! each in its own copy of a `ci` store and run. Every case must end with a non-zero exit and a
//! message naming the file or key — no panic, no abort, no hang (60 s), no more than 4 GiB of
//! data memory — and leave every file it was given as it was.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use omrl_bench::lock::DirLock;
use omrl_bench::profile::BUILTIN;
use omrl_bench::store::{MANIFEST, Manifest, policy_file_name, task_file_name};
use omrl_bench::train::{CHECKPOINT, TrainOptions, train};
use sha2::{Digest, Sha256};

const TIMEOUT: Duration = Duration::from_secs(60);
const DATA_LIMIT: u64 = 4 << 30;

/// A `ci` Point-Robot store (`data/`) and a finished `ci` CSRO run on it (`run/`), made once.
fn fixture() -> &'static Path {
    static FIXTURE: OnceLock<tempfile::TempDir> = OnceLock::new();
    FIXTURE
        .get_or_init(|| {
            let dir = tempfile::tempdir().unwrap();
            omrl_tests::ci_store(&dir.path().join("data"), "point-robot");
            train(&TrainOptions {
                data: dir.path().join("data"),
                family: None,
                method: "csro".into(),
                seed: 0,
                profile: "ci".into(),
                out: dir.path().join("run"),
                resume: false,
                max_iterations: None,
                progress: false,
            })
            .unwrap();
            dir
        })
        .path()
}

fn copy_tree(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for entry in fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        let target = to.join(path.file_name().unwrap());
        if path.is_dir() { copy_tree(&path, &target) } else { fs::copy(&path, &target).map(|_| ()).unwrap() }
    }
}

/// Every entry below `dir`: regular files by content hash, symlinks by target, others by kind
/// (a FIFO is never opened).
fn tree(dir: &Path) -> BTreeMap<String, String> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, String>) {
        for entry in fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.strip_prefix(root).unwrap().display().to_string();
            let meta = fs::symlink_metadata(&path).unwrap();
            let value = if meta.file_type().is_symlink() {
                format!("-> {}", fs::read_link(&path).unwrap().display())
            } else if meta.is_dir() {
                walk(root, &path, out);
                continue;
            } else if meta.is_file() && meta.len() < (64 << 20) {
                hex::encode(Sha256::digest(fs::read(&path).unwrap()))
            } else {
                format!("{:?} of {} bytes", meta.file_type(), meta.len())
            };
            out.insert(name, value);
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// What one run of the program did.
struct Outcome {
    code: Option<i32>,
    stderr: String,
}

/// Runs `omrl ARGS` in `cwd` under the corpus's limits; a run past [`TIMEOUT`] is killed and
/// reported as a hang.
fn omrl(cwd: &Path, args: &[&str]) -> Outcome {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_omrl-under-test"));
    cmd.args(args)
        .current_dir(cwd)
        .env("RAYON_NUM_THREADS", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        // SAFETY: setrlimit is async-signal-safe; the closure allocates nothing.
        unsafe {
            cmd.pre_exec(|| {
                let limit = libc::rlimit { rlim_cur: DATA_LIMIT, rlim_max: DATA_LIMIT };
                if libc::setrlimit(libc::RLIMIT_DATA, &limit) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    let mut child = cmd.spawn().unwrap();
    let start = Instant::now();
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stderr, &mut s).unwrap();
        s
    });
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > TIMEOUT {
            child.kill().unwrap();
            panic!("omrl {args:?} hung (killed after {TIMEOUT:?})");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Outcome { code: status.code(), stderr: reader.join().unwrap() }
}

/// A bad input: what to do to a fresh copy of the fixture, the command, and what the error
/// message must name.
struct Case {
    name: &'static str,
    setup: Box<dyn Fn(&Path)>,
    args: Vec<String>,
    cwd: &'static str,
    expect: Vec<&'static str>,
}

fn case(name: &'static str, setup: impl Fn(&Path) + 'static, args: &str, expect: &[&'static str]) -> Case {
    Case {
        name,
        setup: Box::new(setup),
        args: args.split_whitespace().map(str::to_owned).collect(),
        cwd: ".",
        expect: expect.to_vec(),
    }
}

/// Runs every case and fails with the list of cases that broke a rule.
fn run_cases(cases: Vec<Case>) {
    let mut failures = Vec::new();
    for c in &cases {
        let work = tempfile::tempdir().unwrap();
        copy_tree(fixture(), work.path());
        (c.setup)(work.path());
        let before = tree(work.path());
        let args: Vec<&str> = c.args.iter().map(String::as_str).collect();
        let out = omrl(&work.path().join(c.cwd), &args);
        let after = tree(work.path());
        let mut problems = Vec::new();
        match out.code {
            None => problems.push("killed by a signal (abort?)".to_owned()),
            Some(0) => problems.push("exit status 0".to_owned()),
            Some(101) => problems.push("exit status 101 (a panic)".to_owned()),
            Some(_) => {}
        }
        if out.stderr.contains("panicked") {
            problems.push("panicked".to_owned());
        }
        for want in &c.expect {
            if !out.stderr.contains(want) {
                problems.push(format!("message lacks `{want}`"));
            }
        }
        if before != after {
            let changed: Vec<&String> =
                before.keys().chain(after.keys()).filter(|k| before.get(*k) != after.get(*k)).collect();
            problems.push(format!("files changed: {changed:?}"));
        }
        if !problems.is_empty() {
            failures.push(format!("{}: {} — stderr: {}", c.name, problems.join("; "), out.stderr.trim()));
        }
    }
    eprintln!("{} cases, {} failed", cases.len(), failures.len());
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

fn ci_profile_with(from: &'static str, to: &'static str) -> impl Fn(&Path) {
    move |dir: &Path| {
        let text = BUILTIN.iter().find(|(n, _)| *n == "ci").unwrap().1;
        assert!(text.contains(from), "ci.toml has no `{from}`");
        fs::write(dir.join("bad.toml"), text.replacen(from, to, 1)).unwrap();
    }
}

fn ci_profile_plus(extra: &'static str) -> impl Fn(&Path) {
    move |dir: &Path| {
        let text = BUILTIN.iter().find(|(n, _)| *n == "ci").unwrap().1;
        fs::write(dir.join("bad.toml"), format!("{text}\n{extra}\n")).unwrap();
    }
}

fn task0(dir: &Path) -> PathBuf {
    dir.join("data").join(task_file_name(0))
}

#[cfg(unix)]
fn mkfifo(path: &Path) {
    let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
}

fn flip_byte(path: PathBuf) -> impl Fn(&Path) {
    move |dir: &Path| {
        let file = dir.join(&path);
        let mut bytes = fs::read(&file).unwrap();
        let i = bytes.len() / 2;
        bytes[i] ^= 0x04;
        fs::write(&file, bytes).unwrap();
    }
}

#[cfg(unix)]
#[test]
fn unbounded_reads_are_refused_unread() {
    let zero_task = |d: &Path| {
        fs::remove_file(task0(d)).unwrap();
        std::os::unix::fs::symlink("/dev/zero", task0(d)).unwrap();
    };
    let sparse_task = |d: &Path| fs::File::create(task0(d)).unwrap().set_len(2 << 30).unwrap();
    let fifo_task = |d: &Path| {
        fs::remove_file(task0(d)).unwrap();
        mkfifo(&task0(d));
    };
    let zero_manifest = |d: &Path| {
        fs::remove_file(d.join("data").join(MANIFEST)).unwrap();
        std::os::unix::fs::symlink("/dev/zero", d.join("data").join(MANIFEST)).unwrap();
    };
    let fifo_manifest = |d: &Path| {
        fs::remove_file(d.join("data").join(MANIFEST)).unwrap();
        mkfifo(&d.join("data").join(MANIFEST));
    };
    let train = "train --data data --profile ci --out fresh";
    run_cases(vec![
        case(
            "task → /dev/zero, verify",
            zero_task,
            "dataset verify data",
            &["task_00.safetensors", "outside"],
        ),
        case("task → /dev/zero, inspect", zero_task, "dataset inspect data", &["task_00.safetensors"]),
        case(
            "task → /dev/zero, export",
            zero_task,
            "dataset export data --npz x.npz",
            &["task_00.safetensors"],
        ),
        case("task → /dev/zero, train", zero_task, train, &["task_00.safetensors"]),
        case("2 GB sparse task", sparse_task, "dataset verify data", &["task_00.safetensors", "more than"]),
        case("FIFO task, verify", fifo_task, "dataset verify data", &["task_00.safetensors", "FIFO"]),
        case("FIFO task, train", fifo_task, train, &["task_00.safetensors", "FIFO"]),
        case("manifest → /dev/zero", zero_manifest, "dataset verify data", &["manifest.json", "outside"]),
        case("FIFO manifest", fifo_manifest, "dataset inspect data", &["manifest.json", "FIFO"]),
        case("FIFO profile", |d: &Path| mkfifo(&d.join("p.toml")), "profile p.toml", &["p.toml", "FIFO"]),
    ]);
}

#[test]
fn sizes_and_counts_that_would_not_fit_are_refused_before_allocating() {
    run_cases(vec![
        case(
            "collect --jobs 1000000",
            |_: &Path| {},
            "collect point-robot --profile ci --out d2 --jobs 1000000",
            &["--jobs"],
        ),
        case(
            "reproduce --jobs 1000000",
            |_: &Path| {},
            "reproduce point-robot --profile ci --jobs 1000000",
            &["--jobs"],
        ),
        case(
            "collect batch_size 2^32",
            ci_profile_with("batch_size = 32", "batch_size = 4294967296"),
            "collect point-robot --profile bad.toml --out d2",
            &["bad.toml", "sac.batch_size"],
        ),
        case(
            "collect hidden_dim 2^32",
            ci_profile_with("hidden_dim = 32", "hidden_dim = 4294967296"),
            "collect point-robot --profile bad.toml --out d2",
            &["bad.toml", "sac.hidden_dim"],
        ),
        case(
            "train net_size 2^32",
            ci_profile_plus("[train.point-robot]\nnet_size = 4294967296"),
            "train --data data --profile bad.toml --out fresh",
            &["bad.toml", "net_size"],
        ),
        case(
            "train latent_size 2^32",
            ci_profile_plus("[train.point-robot]\nlatent_size = 4294967296"),
            "train --data data --profile bad.toml --out fresh",
            &["bad.toml", "latent_size"],
        ),
        case(
            "train wide and large batch",
            ci_profile_plus("[train.point-robot]\nnet_size = 65536\nbatch_size = 1048576"),
            "train --data data --profile bad.toml --out fresh",
            &["bad.toml", "GiB"],
        ),
        case(
            "eval --repeats 2^32-1",
            |_: &Path| {},
            "eval run --protocol np --repeats 4294967295",
            &["num_evals"],
        ),
        case(
            "reproduce --seeds 0",
            |_: &Path| {},
            "reproduce point-robot --profile ci --seeds 0",
            &["--seeds"],
        ),
    ]);
}

#[test]
fn non_finite_and_out_of_range_hyperparameters_are_named() {
    let collect = "collect point-robot --profile bad.toml --out d2";
    let train = "train --data data --profile bad.toml --out fresh";
    let point = |extra: &'static str| ci_profile_plus(extra);
    run_cases(vec![
        case(
            "actor_lr nan",
            ci_profile_with("actor_lr = 1e-4", "actor_lr = nan"),
            collect,
            &["sac.actor_lr"],
        ),
        case(
            "critic_lr inf",
            ci_profile_with("critic_lr = 1e-4", "critic_lr = inf"),
            collect,
            &["sac.critic_lr"],
        ),
        case(
            "alpha_lr -1",
            ci_profile_with("alpha_lr = 1e-4", "alpha_lr = -1.0"),
            collect,
            &["sac.alpha_lr"],
        ),
        case(
            "init_temperature nan",
            ci_profile_with("init_temperature = 0.1", "init_temperature = nan"),
            collect,
            &["sac.init_temperature"],
        ),
        case(
            "adam_betas nan",
            ci_profile_with("adam_betas = [0.9, 0.999]", "adam_betas = [nan, 0.999]"),
            collect,
            &["sac.adam_betas[0]"],
        ),
        case(
            "adam_betas 1.5",
            ci_profile_with("adam_betas = [0.9, 0.999]", "adam_betas = [1.5, 0.999]"),
            collect,
            &["sac.adam_betas[0]"],
        ),
        case(
            "log_std_bounds nan",
            ci_profile_with("log_std_bounds = [-5.0, 2.0]", "log_std_bounds = [nan, 2.0]"),
            collect,
            &["sac.log_std_bounds"],
        ),
        case("reward_scale nan", point("[train.point-robot]\nreward_scale = nan"), train, &["reward_scale"]),
        case(
            "club_loss_weight nan",
            point("[train.point-robot.csro]\nclub_loss_weight = nan"),
            train,
            &["csro.club_loss_weight"],
        ),
        case(
            "z_loss_weight inf",
            point("[train.point-robot.csro]\nz_loss_weight = inf"),
            train,
            &["csro.z_loss_weight"],
        ),
        case(
            "policy_mean_reg_weight nan",
            point("[train.point-robot]\npolicy_mean_reg_weight = nan"),
            train,
            &["policy_mean_reg_weight"],
        ),
        case(
            "kl_lambda nan",
            point("[train.point-robot.pearl]\nkl_lambda = nan"),
            train,
            &["pearl.kl_lambda"],
        ),
        case("prior_std 0", point("[train.point-robot.pearl]\nprior_std = 0.0"), train, &["pearl.prior_std"]),
        case(
            "corro temperature 0",
            point("[train.point-robot.corro]\ntemperature = 0.0"),
            train,
            &["`corro.temperature` = 0: must be a finite number > 0"],
        ),
    ]);
}

#[test]
fn damaged_checkpoints_and_stores_are_refused_naming_the_file() {
    let moved_split = |d: &Path| {
        let path = d.join("data").join(MANIFEST);
        let mut m: Manifest = serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
        let test_task = m.split.test.pop().unwrap();
        m.split.train.push(test_task);
        fs::write(&path, m.to_json()).unwrap();
    };
    // A valid store of the same shape with other data: collected with another seed.
    let other_data = |d: &Path| {
        fs::remove_dir_all(d.join("data")).unwrap();
        omrl_tests::ci_store_seeded(&d.join("data"), "point-robot", 1);
    };
    let checkpoint = |file: &str| PathBuf::from("run").join(CHECKPOINT).join(file);
    run_cases(vec![
        case(
            "a store with other data, resume",
            other_data,
            "train --data data --profile ci --out run --resume",
            &["run.json", "trained on other data", "data_checksum"],
        ),
        case(
            "a store with other data, eval",
            other_data,
            "eval run --protocol np --data data",
            &["not the one the run was trained on", "data_checksum"],
        ),
        case(
            "flipped byte in backbone.bpk, eval",
            flip_byte(checkpoint("backbone.bpk")),
            "eval run --protocol np",
            &["backbone.bpk", "checksum mismatch"],
        ),
        case(
            "flipped byte in v_target.bpk, resume",
            flip_byte(checkpoint("v_target.bpk")),
            "train --data data --profile ci --out run --resume",
            &["v_target.bpk", "checksum mismatch"],
        ),
        case(
            "flipped byte in learner.json, eval",
            flip_byte(checkpoint("learner.json")),
            "eval run --protocol offline",
            &["learner.json"],
        ),
        case(
            "split moved, checksum recomputed",
            moved_split,
            "dataset verify data",
            &["manifest.json", "`split`"],
        ),
        case(
            "flipped byte in a task file",
            flip_byte(PathBuf::from("data").join(task_file_name(3))),
            "dataset verify data",
            &["task_03.safetensors", "checksum"],
        ),
    ]);
}

#[test]
fn no_writer_loses_anothers_files() {
    let foreign = |d: &Path| {
        fs::create_dir(d.join("u")).unwrap();
        fs::write(d.join("u").join(task_file_name(0)), b"someone else's").unwrap();
    };
    let pid = std::process::id().to_string();
    let pid: &'static str = Box::leak(pid.into_boxed_str());
    let locked = |sub: &'static str| {
        move |d: &Path| {
            // The lock lives as long as the test process; its file is in the case's copy.
            Box::leak(Box::new(DirLock::acquire(&d.join(sub), "held by the test").unwrap()));
        }
    };
    run_cases(vec![
        case(
            "collect into a directory of other files",
            foreign,
            "collect point-robot --profile ci --out u",
            &["not empty", "task_00.safetensors"],
        ),
        case(
            "a second collect into a store",
            locked("data"),
            "collect point-robot --profile ci --out data",
            &["being written by another omrl process", pid],
        ),
        case(
            "a second writer of a run",
            locked("run"),
            "train --data data --profile ci --out run --resume",
            &["being written by another omrl process", pid],
        ),
        case("eval of a run being written", locked("run"), "eval run --protocol np", &["being written", pid]),
        case(
            "shift of a run being written",
            locked("run"),
            "shift run --protocol np",
            &["being written", pid],
        ),
    ]);
}

#[test]
fn io_errors_name_their_path_and_say_the_right_thing() {
    let mut cases = vec![
        case(
            "train --out FILE",
            |d: &Path| fs::write(d.join("afile"), b"x").unwrap(),
            "train --data data --profile ci --out afile",
            &["afile", "not a directory"],
        ),
        case(
            "--resume of a directory without run.json",
            |d: &Path| {
                fs::create_dir(d.join("notarun")).unwrap();
                fs::write(d.join("notarun").join("notes.txt"), b"x").unwrap();
            },
            "train --data data --profile ci --out notarun --resume",
            &["notarun", "no run.json"],
        ),
        Case {
            cwd: "elsewhere",
            ..case(
                "eval of a run whose data path is relative",
                |d: &Path| {
                    fs::create_dir(d.join("elsewhere")).unwrap();
                    let spec = d.join("run").join("run.json");
                    let text = fs::read_to_string(&spec).unwrap();
                    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                    let mut v = v;
                    v["data_dir"] = "data".into();
                    fs::write(&spec, serde_json::to_string_pretty(&v).unwrap()).unwrap();
                },
                "eval ../run --protocol np",
                &["relative", "--data"],
            )
        },
    ];
    if cfg!(target_os = "linux") {
        cases.push(case(
            "train --out on a read-only file system",
            |_: &Path| {},
            "train --data data --profile ci --out /proc/omrl-run",
            &["/proc/omrl-run"],
        ));
    }
    run_cases(cases);
}

#[test]
fn eval_with_another_seed_keeps_the_reference_result() {
    let work = tempfile::tempdir().unwrap();
    copy_tree(fixture(), work.path());
    let eval = work.path().join("run").join("eval");
    for args in [
        &["eval", "run", "--protocol", "offline"][..],
        &["eval", "run", "--protocol", "offline", "--seed", "5"],
    ] {
        let out = omrl(work.path(), args);
        assert_eq!(out.code, Some(0), "{}", out.stderr);
    }
    let (reference, seeded) = (eval.join("offline-test.json"), eval.join("offline-test-s5.json"));
    assert!(reference.exists() && seeded.exists());
    assert_ne!(fs::read(reference).unwrap(), fs::read(seeded).unwrap(), "two seeds, two results");
}

/// One random change to `bytes`: a flipped bit, a replaced byte, a truncation, appended bytes,
/// a duplicated slice or a zeroed range.
fn mutate(bytes: &[u8], rng: &mut impl rand::Rng) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let n = b.len().max(1);
    match rng.random_range(0..6) {
        0 => {
            let i = rng.random_range(0..n).min(b.len().saturating_sub(1));
            if let Some(x) = b.get_mut(i) {
                *x ^= 1 << rng.random_range(0..8);
            }
        }
        1 => {
            let i = rng.random_range(0..n).min(b.len().saturating_sub(1));
            if let Some(x) = b.get_mut(i) {
                *x = rng.random();
            }
        }
        2 => b.truncate(rng.random_range(0..n)),
        3 => b.extend((0..rng.random_range(1..64)).map(|_| rng.random::<u8>())),
        4 => {
            let (i, len) = (rng.random_range(0..n), rng.random_range(1..32));
            let slice: Vec<u8> = b.iter().skip(i).take(len).copied().collect();
            b.splice(i.min(b.len())..i.min(b.len()), slice);
        }
        _ => {
            let i = rng.random_range(0..n).min(b.len());
            let end = (i + rng.random_range(1..16)).min(b.len());
            b[i..end].fill(0);
        }
    }
    b
}

/// Mutation rounds per file kind: `OMRL_FUZZ_ITERATIONS`, 150 by default (CI's bounded run).
fn fuzz_iterations() -> usize {
    std::env::var("OMRL_FUZZ_ITERATIONS").ok().and_then(|v| v.parse().ok()).unwrap_or(150)
}

/// The byte mutator over the store's manifest and task files and the checkpoint's files: after
/// any one change, opening and verifying must either fail (no panic) or give exactly the
/// original content — never a different dataset or learner.
#[test]
fn mutated_store_and_checkpoint_files_never_load_as_something_else() {
    use omrl_bench::store::Store;
    use omrl_bench::train::{RunSpec, load_checkpoint};
    use rand::SeedableRng;
    let work = tempfile::tempdir().unwrap();
    copy_tree(fixture(), work.path());
    let (data, run) = (work.path().join("data"), work.path().join("run"));
    let original = Store::open(&data).unwrap();
    let original_tasks = original.verify().unwrap();
    let spec = RunSpec::read(&run).unwrap();
    let checkpoint = run.join(CHECKPOINT);
    let mut targets = vec![
        data.join(MANIFEST),
        data.join(task_file_name(0)),
        data.join(task_file_name(7)),
        data.join(policy_file_name(7)),
    ];
    let mut names: Vec<PathBuf> = fs::read_dir(&checkpoint).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    targets.extend(names);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
    let mut failures = Vec::new();
    let mut outcomes = BTreeMap::<&str, usize>::new();
    for target in &targets {
        let pristine = fs::read(target).unwrap();
        for round in 0..fuzz_iterations() {
            let bad = mutate(&pristine, &mut rng);
            fs::write(target, &bad).unwrap();
            let in_store = target.starts_with(&data);
            let verdict = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                if in_store {
                    match Store::open(&data).and_then(|s| Ok((s.manifest().clone(), s.verify()?))) {
                        Err(_) => "refused",
                        Ok((m, tasks)) if m == *original.manifest() && tasks == original_tasks => {
                            "same content"
                        }
                        Ok(_) => "LOADED SOMETHING ELSE",
                    }
                } else {
                    match load_checkpoint(&run, &spec) {
                        Err(_) => "refused",
                        // Only the record's own JSON layout may change without changing content.
                        Ok(_) if bad == pristine || target.ends_with("checksums.json") => "same content",
                        Ok(_) => "LOADED SOMETHING ELSE",
                    }
                }
            }));
            let verdict = verdict.unwrap_or("PANICKED");
            *outcomes.entry(verdict).or_default() += 1;
            if verdict.chars().all(|c| !c.is_lowercase()) {
                failures.push(format!("{} round {round}: {verdict}", target.display()));
            }
        }
        fs::write(target, &pristine).unwrap();
    }
    eprintln!("{} files × {} mutations: {outcomes:?}", targets.len(), fuzz_iterations());
    assert!(failures.is_empty(), "{outcomes:?}\n{}", failures.join("\n"));
    assert!(outcomes["refused"] > targets.len() * fuzz_iterations() / 2, "{outcomes:?}");
}
