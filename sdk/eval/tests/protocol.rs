//! The protocol runner end to end on small specs: behaviour cloning from state features
//! learns a task from its expert's demonstrations, a run interrupted and started again gives
//! the results of an uninterrupted one, image encoders run through the same path, and bad
//! specs are refused with the place of the mistake.

use std::path::{Path, PathBuf};

use dexforge_eval::spec::{DemoKind, DitSpec, EvalScenes, Labels, PolicyKind, TaskDemos};
use dexforge_eval::{EvalSpec, Evaluation, Event, run};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-eval-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn spec(text: &str) -> EvalSpec {
    EvalSpec::from_toml(text).unwrap_or_else(|e| panic!("{e}"))
}

/// Everything of an evaluation but its wall time.
fn outcome(e: &Evaluation) -> (String, String, String, u64, usize, usize, u64, u64) {
    (
        e.task.clone(),
        e.encoder.clone(),
        e.view.clone(),
        e.seed,
        e.step,
        e.successes,
        e.train_loss.to_bits(),
        e.mean_steps.to_bits(),
    )
}

fn log(dir: &Path) -> Vec<Evaluation> {
    dexforge_eval::runner::read_log(&dir.join("evaluations.jsonl")).unwrap()
}

const RELOCATE_STATE: &str = r#"
tasks = ["relocate"]
seeds = [0]
train_steps = 2000
eval_every = 1000
rollouts = 20
[[encoders]]
name = "state"
"#;

#[test]
fn bc_from_state_learns_relocate_from_dapg_policy_rollouts() {
    let out = tmp("relocate-state");
    let report = run(&spec(RELOCATE_STATE), &out, &mut |_| {}).unwrap();
    let evals = log(&out);
    assert_eq!(evals.len(), 2, "an evaluation at 1000 and 2000 steps");
    assert!(
        evals[1].train_loss < evals[0].train_loss,
        "training loss falls: {} then {}",
        evals[0].train_loss,
        evals[1].train_loss
    );
    let cell = report.cell("relocate", "state").unwrap();
    assert!(cell.mean > 0.0, "success above zero: {:?}", evals);
    // The best over evaluations is what the table reports.
    let best = evals.iter().map(|e| e.success_rate).fold(0.0, f64::max);
    assert_eq!(cell.mean, best);
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(table.contains("| state |"), "{table}");
    assert!(
        table.contains(&format!("{:.1} ± 0.0", 100.0 * best)),
        "{table}"
    );
    // The caption says what the number is and over how much.
    assert!(
        table.contains("each run's best of its 2 evaluations of 20 rollouts")
            && table.contains("n = 1 runs"),
        "{table}"
    );
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        3,
        "a header and two evaluations:\n{csv}"
    );
    let png = std::fs::read(out.join("curves/relocate.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // Finished runs keep no checkpoint; the demonstrations stay for a later spec. A DAPG
    // task trains on its DAPG policy's rollouts unless the spec says otherwise, and the log
    // says so.
    assert!(!out.join("runs/relocate/state/-/seed-0/step-2000").exists());
    assert!(out.join("demos/relocate-dapg-policy.zarr").exists());
    assert!(evals.iter().all(|e| e.demos == "dapg-policy"), "{evals:?}");
}

/// The published protocol's demonstrations of door: 25 whole-horizon rollouts of the DAPG
/// policy. BC from state learns them within a few thousand steps; the scripted expert's
/// episodes gave 0 of 50 over 5,000 steps (BENCHMARKS.md).
#[test]
fn bc_from_state_learns_door_from_dapg_policy_rollouts() {
    let out = tmp("door-state");
    let text = r#"
tasks = ["door"]
seeds = [0]
train_steps = 3000
eval_every = 1000
rollouts = 10
[[encoders]]
name = "state"
"#;
    run(&spec(text), &out, &mut |_| {}).unwrap();
    let evals = log(&out);
    let best = evals.iter().map(|e| e.successes).max().unwrap();
    assert!(
        best >= 5,
        "at least 5 of 10 rollouts succeed at some evaluation: {evals:?}"
    );
    let episodes =
        dexforge_demos::stored::read_episodes(&out.join("demos/door-dapg-policy.zarr"), "door")
            .unwrap();
    assert_eq!(episodes.len(), 25);
    assert!(
        episodes
            .iter()
            .all(|e| e.actions.len() == 200 && e.meta.source == "dapg-policy"),
        "whole horizons"
    );
}

#[test]
fn each_evaluation_sees_new_scenes_unless_fixed() {
    let s = spec("tasks = [\"door\"]\nrollouts = 50\n[[encoders]]\nname = \"state\"\n");
    assert_eq!(s.eval_scenes, EvalScenes::Harness);
    let bases: Vec<u64> = (0..3).map(|k| s.eval_base(k)).collect();
    assert_eq!(
        bases,
        [1_000_000, 1_000_050, 1_000_100],
        "disjoint sets of 50 seeds"
    );
    let fixed =
        spec("tasks = [\"door\"]\neval_scenes = \"fixed\"\n[[encoders]]\nname = \"state\"\n");
    assert!((0..3).all(|k| fixed.eval_base(k) == 1_000_000));
}

#[test]
fn demonstrations_default_to_the_dapg_policy_for_dapg_tasks_and_stay_selectable() {
    let s = spec("tasks = [\"family:dapg\", \"pan\"]\n[[encoders]]\nname = \"state\"\n");
    for t in ["door", "hammer", "pen", "relocate"] {
        assert_eq!(s.demos.kind_of(t), DemoKind::DapgPolicy, "{t}");
    }
    assert_eq!(s.demos.kind_of("pan"), DemoKind::ExpertDart);
    // The twin: DART's episodes where its expert recovers from the noise, plain ones elsewhere.
    assert_eq!(s.demos.kind_of("orca-bottle"), DemoKind::ExpertDart);
    assert_eq!(s.demos.kind_of("orca-sponge"), DemoKind::Expert);
    assert_eq!(s.demos.kind_of("orca-pan"), DemoKind::Expert);
    let expert =
        spec("tasks = [\"door\"]\n[demos]\nsource = \"expert\"\n[[encoders]]\nname = \"state\"\n");
    assert_eq!(expert.demos.kind_of("door"), DemoKind::Expert);
    // A source that does not fit a task is refused before anything runs.
    let e = EvalSpec::from_toml(
        "tasks = [\"pan\"]\n[demos]\nsource = \"dapg-policy\"\n[[encoders]]\nname = \"state\"\n",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("task 'pan' has no DAPG policy"), "{e}");
    let e = EvalSpec::from_toml(
        "tasks = [\"door\"]\n[demos]\nsource = \"dapg-human\"\n[[encoders]]\nname = \"state\"\n",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("DAPG demonstration pickle in `demos.paths`"),
        "{e}"
    );
}

const TINY: &str = r#"
tasks = ["relocate"]
seeds = [3, 4]
train_steps = 60
eval_every = 20
rollouts = 3
horizon = 40
[[encoders]]
name = "state"
[demos]
n = 2
"#;

#[test]
fn resumed_run_equals_uninterrupted_run() {
    resume_equals_uninterrupted(TINY, "mlp");
}

/// A small DiT (executing chunks of 4 actions) through the same loop.
const TINY_DIT: &str = r#"
[dit]
hidden = 32
heads = 2
blocks = 1
ff = 64
chunk = 4
batch_size = 8
warmup_steps = 5
"#;

#[test]
fn resumed_dit_run_equals_uninterrupted_run() {
    resume_equals_uninterrupted(&format!("policy = \"dit\"{TINY}{TINY_DIT}"), "dit");
}

fn resume_equals_uninterrupted(text: &str, name: &str) {
    let s = spec(text);
    let whole = tmp(&format!("resume-whole-{name}"));
    run(&s, &whole, &mut |_| {}).unwrap();
    let cut = tmp(&format!("resume-cut-{name}"));
    // Stop the run (as a crash would) after its fourth logged evaluation: mid-way through the
    // second seed's run.
    let mut seen = 0;
    let crashed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run(&s, &cut, &mut |e| {
            if let Event::Evaluated { .. } = e {
                seen += 1;
                if seen == 4 {
                    panic!("stopped");
                }
            }
        })
    }));
    assert!(crashed.is_err());
    assert_eq!(log(&cut).len(), 4);
    // A last record cut short by the crash is dropped, not an error.
    let log_path = cut.join("evaluations.jsonl");
    let mut logged = std::fs::read_to_string(&log_path).unwrap();
    logged.push_str("{\"task\": \"relo");
    std::fs::write(&log_path, logged).unwrap();
    // A folder written before the spec had `device` (its spec.toml without the line) resumes.
    let saved_spec = cut.join("spec.toml");
    let saved = std::fs::read_to_string(&saved_spec).unwrap();
    let older = saved.replace("device = \"cpu\"\n", "");
    assert_ne!(older, saved);
    std::fs::write(&saved_spec, older).unwrap();
    let mut resumed_at = Vec::new();
    run(&s, &cut, &mut |e| {
        if let Event::RunStart { from_step, .. } = e {
            resumed_at.push(from_step);
        }
    })
    .unwrap();
    assert_eq!(
        resumed_at,
        vec![20],
        "only the unfinished run continues, from step 20"
    );
    let a: Vec<_> = log(&whole).iter().map(outcome).collect();
    let b: Vec<_> = log(&cut).iter().map(outcome).collect();
    assert_eq!(a, b);
    assert_eq!(a.len(), 6);
    // A different spec on the same folder is refused rather than mixed in.
    let other = spec(&text.replace("rollouts = 3", "rollouts = 4"));
    let err = run(&other, &cut, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("another spec"), "{err}");
}

#[test]
fn image_encoder_runs_from_rendered_views_and_caches_features() {
    let weights = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../encoders/tests/fixtures/vit_dino.pth")
        .canonicalize()
        .unwrap();
    let text = format!(
        r#"
tasks = ["door"]
views = ["vil_camera"]
seeds = [0]
train_steps = 10
eval_every = 10
rollouts = 2
horizon = 5
[render]
quality = "fast"
size = 32
[demos]
n = 1
[[encoders]]
name = "dino-vitb16"
weights = "{}"
heads = 2
label = "tiny-vit"
"#,
        weights.display()
    );
    let s = spec(&text);
    let out = tmp("pixels");
    run(&s, &out, &mut |_| {}).unwrap();
    let evals = log(&out);
    assert_eq!(evals.len(), 1);
    assert_eq!(evals[0].render, "fast");
    assert!(
        evals[0].encoder_id.starts_with("dino-vitb16"),
        "{}",
        evals[0].encoder_id
    );
    let cache = out.join("features/door/tiny-vit/vil_camera");
    let key = std::fs::read_to_string(cache.join("key.json")).unwrap();
    assert!(key.contains(&evals[0].encoder_id));
    // A second spec over the same demonstrations and view reuses the cached features: the
    // embedding stage does not run again.
    let more = spec(&text.replace("rollouts = 2", "rollouts = 1"));
    let out2 = tmp("pixels-2");
    std::fs::create_dir_all(out2.join("features/door/tiny-vit")).unwrap();
    std::fs::create_dir_all(out2.join("demos")).unwrap();
    copy_dir(
        &out.join("demos/door-dapg-policy.zarr"),
        &out2.join("demos/door-dapg-policy.zarr"),
    );
    copy_dir(&cache, &out2.join("features/door/tiny-vit/vil_camera"));
    let mut embedded = false;
    run(&more, &out2, &mut |e| {
        if let Event::Prepare { what, .. } = e {
            embedded |= what.contains("features");
        }
    })
    .unwrap();
    assert!(!embedded, "cached features were recomputed");
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &p);
        } else {
            std::fs::copy(e.path(), p).unwrap();
        }
    }
}

#[test]
fn bad_specs_are_refused_with_the_place() {
    let err = |t: &str| EvalSpec::from_toml(t).unwrap_err().to_string();
    let e = err("tasks = [\"door\"]\nrolouts = 5\n[[encoders]]\nname = \"state\"\n");
    assert!(e.contains("rolouts") && e.contains("spec:2:1: "), "{e}");
    let e = err("tasks = [\"dooor\"]\n[[encoders]]\nname = \"state\"\n");
    assert!(e.contains("dooor"), "{e}");
    let e = err("tasks = [\"door\"]\n[[encoders]]\nname = \"dino-vitb61\"\nweights = \"w.pth\"\n");
    assert!(e.contains("unknown encoder 'dino-vitb61'"), "{e}");
    let e = err("tasks = [\"door\"]\n[[encoders]]\nname = \"dino-vitb16\"\n");
    assert!(e.contains("needs `weights`"), "{e}");
    let e = err("tasks = [\"door\"]\nviews = [\"left\"]\n[[encoders]]\nname = \"state\"\n");
    assert!(e.contains("view 'left'") && e.contains("vil_camera"), "{e}");
    let e = err("tasks = [\"door\"]\ntrain_steps = 0\n[[encoders]]\nname = \"state\"\n");
    assert!(e.contains("train_steps"), "{e}");
    // Python encoders: a factory named as module:attribute, weights through its kwargs.
    let py = "tasks = [\"door\"]\n[[encoders]]\nname = \"mine\"\n";
    let e = err(&format!("{py}python = \"mine.make\"\n"));
    assert!(e.contains("is not \"package.module:factory\""), "{e}");
    let e = err(&format!("{py}python = \"m:make\"\nweights = \"w.pth\"\n"));
    assert!(e.contains("through `kwargs`"), "{e}");
    let e = err(&format!("{py}kwargs = {{ a = 1 }}\n"));
    assert!(e.contains("belong to Python encoders"), "{e}");
    let ok = spec(&format!(
        "{py}python = \"pkg.mod:make\"\nkwargs = {{ layer = 11 }}\n"
    ));
    assert!(ok.encoders[0].is_external() && !ok.encoders[0].is_state());
    // Run from Rust without the encoder given: the error says how to run it, before any
    // demonstration is generated.
    let out = tmp("python-encoder");
    let e = run(&ok, &out, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("python -m dexforge eval run"), "{e}");
    assert!(!out.join("demos").exists());
    // A weights file that is not there is named before anything runs, even when an earlier
    // run (the state encoder's) would first generate the demonstrations.
    let s = spec(
        "tasks = [\"door\"]\n[[encoders]]\nname = \"state\"\n[[encoders]]\nname = \"dino-vitb16\"\nweights = \"/nonexistent/w.pth\"\n",
    );
    let out = tmp("missing-weights");
    let e = run(&s, &out, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("/nonexistent/w.pth"), "{e}");
    // Before any demonstration is generated.
    assert!(
        !out.join("demos").exists(),
        "demonstrations were made first"
    );
    // So is a dataset of demos.paths that is not there, whichever task it is for.
    let s = spec(
        "tasks = [\"door\", \"pen\"]\n[demos]\npaths = { pen = \"/nonexistent/pen.zarr\" }\n[[encoders]]\nname = \"state\"\n",
    );
    let out = tmp("missing-demos");
    let e = run(&s, &out, &mut |_| {}).unwrap_err().to_string();
    assert!(
        e.contains("/nonexistent/pen.zarr") && e.contains("demos.paths"),
        "{e}"
    );
    assert!(
        !out.join("demos").exists(),
        "door's demonstrations were made first"
    );
}

#[test]
fn the_device_is_the_cpu_unless_named_and_is_checked() {
    let base = "tasks = [\"door\"]\n[[encoders]]\nname = \"state\"\n";
    assert_eq!(spec(base).device, "cpu");
    let err = |t: String| EvalSpec::from_toml(&t).unwrap_err().to_string();
    let e = err(format!("device = \"gpu\"\n{base}"));
    assert!(
        e.contains("'gpu'") && e.contains("cpu, cuda or cuda:N"),
        "{e}"
    );
    let e = err(format!("device = \"cuda:x\"\n{base}"));
    assert!(e.contains("'cuda:x'"), "{e}");
    #[cfg(not(feature = "cuda"))]
    for d in ["cuda", "cuda:1"] {
        let e = err(format!("device = \"{d}\"\n{base}"));
        assert!(
            e.contains("no CUDA support") && e.contains("--features cuda"),
            "{e}"
        );
    }
    // A CUDA build takes a GPU the driver sees and refuses one it does not, saying why.
    #[cfg(feature = "cuda")]
    {
        match dexforge_eval::cuda::probe(0) {
            Ok(_) => assert_eq!(spec(&format!("device = \"cuda\"\n{base}")).device, "cuda"),
            Err(why) => {
                let e = err(format!("device = \"cuda\"\n{base}"));
                assert!(
                    e.contains(&why.to_string()) && e.contains("device = \"cpu\""),
                    "{e}"
                );
            }
        }
        let e = err(format!("device = \"cuda:4096\"\n{base}"));
        assert!(e.contains("'cuda:4096', but "), "{e}");
    }
    // The shipped DiT spec: the paper's DiT under the published protocol.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let d = EvalSpec::from_file(&root.join("examples/eval/dit-state.toml")).unwrap();
    assert_eq!(d.policy, PolicyKind::Dit);
    assert_eq!(d.tasks, ["relocate", "pan"]);
    assert_eq!(d.dit, DitSpec::default());
    assert_eq!(
        (
            d.dit.obs_window,
            d.dit.chunk,
            d.dit.hidden,
            d.dit.heads,
            d.dit.blocks,
            d.dit.ff
        ),
        (2, 10, 512, 8, 6, 2048)
    );
    assert_eq!(
        (d.train_steps, d.eval_every, d.rollouts),
        (20_000, 1_000, 50)
    );
}

#[test]
fn the_default_spec_is_the_published_protocol() {
    let s = spec("tasks = [\"pan\"]\n[[encoders]]\nname = \"state\"\n");
    assert_eq!(
        (
            s.train_steps,
            s.eval_every,
            s.rollouts,
            s.demos.for_task("door").n
        ),
        (20_000, 1_000, 50, 25)
    );
    // The tool tasks' default: their scripted expert, DART's way.
    let dart = TaskDemos {
        kind: DemoKind::ExpertDart,
        n: 100,
        whole_episodes: true,
        expert_noise: Some(0.1),
        labels: Labels::Expert,
    };
    assert_eq!(s.demos.for_task("pan"), dart);
    for t in ["brush", "drill", "iron", "orca-bottle"] {
        assert_eq!(s.demos.for_task(t), dart, "{t}");
    }
    // The twin's sponge and pan stay their scripted experts' episodes as they are made for
    // `dexforge demos`: 50 for the sponge and 100 for the pan.
    for (t, n) in [
        ("orca-sponge", 50),
        ("orca-sponge-unseen", 50),
        ("orca-pan", 100),
        ("orca-pan-distractor", 100),
    ] {
        assert_eq!(s.demos.kind_of(t), DemoKind::Expert, "{t}");
        assert_eq!(s.demos.for_task(t).n, n, "{t}");
    }
    // The sponge's 50 are for the episodes a spec makes: a named dataset, or another
    // source, keeps its own default.
    let s = spec(
        "tasks = [\"orca-sponge\"]\n[demos.paths]\norca-sponge = \"s.zarr\"\n[[encoders]]\nname = \"state\"\n",
    );
    assert_eq!(s.demos.for_task("orca-sponge").n, 25);
    let s = spec(
        "tasks = [\"orca-sponge\"]\n[demos]\nsource = \"expert-dart\"\n[[encoders]]\nname = \"state\"\n",
    );
    assert_eq!(s.demos.for_task("orca-sponge").n, 100);
    let s = spec("tasks = [\"orca-sponge\"]\n[demos]\nn = 25\n[[encoders]]\nname = \"state\"\n");
    assert_eq!(s.demos.for_task("orca-sponge").n, 25);
    // Each of its settings can be changed; `expert` is the scripted expert as it was.
    let s = spec(
        "tasks = [\"pan\"]\n[demos]\nn = 30\nexpert_noise = 0.2\n[[encoders]]\nname = \"state\"\n",
    );
    let pan = s.demos.for_task("pan");
    assert_eq!((pan.n, pan.expert_noise), (30, Some(0.2)));
    let s =
        spec("tasks = [\"pan\"]\n[demos]\nsource = \"expert\"\n[[encoders]]\nname = \"state\"\n");
    let pan = s.demos.for_task("pan");
    assert_eq!(
        (pan.n, pan.whole_episodes, pan.expert_noise, pan.labels),
        (25, false, None, Labels::Stored)
    );
    assert_eq!(s.seeds, vec![0, 1, 2]);
    assert_eq!(s.eval_steps().len(), 20);
    assert_eq!(s.views_of("pan"), vec!["left", "right", "top"]);
    assert_eq!(
        s.horizon, None,
        "the task's own horizon (750 for the tool tasks)"
    );
    assert_eq!(s.action_noise, None, "the task's own action noise");
}

#[test]
fn tasks_are_chosen_by_family_in_the_papers_order() {
    let s = spec(
        "tasks = [\"family:dapg\", \"pen\", \"family:tool\"]\n[[encoders]]\nname = \"state\"\n[demos.paths]\nhammer = \"h.zarr\"\n",
    );
    let paper = [
        "door", "hammer", "pen", "relocate", "pan", "brush", "drill", "iron",
    ];
    assert_eq!(
        s.tasks, paper,
        "a family expands in order, a repeat is dropped"
    );
    // The shipped protocol spec scores the eight tasks through the two families.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let p = EvalSpec::from_file(&root.join("examples/eval/protocol.toml")).unwrap();
    assert_eq!(p.tasks, paper);
    let e = EvalSpec::from_toml("tasks = [\"family:tools\"]\n[[encoders]]\nname = \"state\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unknown family 'tools'") && e.contains("dapg, tool, twin"),
        "{e}"
    );
}

#[test]
fn a_task_file_is_found_beside_the_spec_and_named_by_its_own_name() {
    let dir = tmp("taskfile-spec");
    std::fs::create_dir_all(dir.join("tasks")).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let pan = std::fs::read_to_string(root.join("envs/tasks/pan.toml")).unwrap();
    let mine = pan.replacen("name = \"pan\"", "name = \"eval_spec_pan\"", 1);
    assert_ne!(mine, pan);
    std::fs::write(dir.join("tasks/mine.toml"), mine).unwrap();
    std::fs::write(
        dir.join("spec.toml"),
        "tasks = [\"tasks/mine.toml\"]\n[[encoders]]\nname = \"state\"\n[demos.paths]\n\"tasks/mine.toml\" = \"mine.zarr\"\n",
    )
    .unwrap();
    // Read from another working directory: the paths resolve against the spec's folder.
    let s = EvalSpec::from_file(&dir.join("spec.toml")).unwrap();
    let task = dir.join("tasks/mine.toml").display().to_string();
    assert_eq!(s.tasks, vec![task.clone()]);
    assert_eq!(s.demos.paths[&task], dir.join("mine.zarr"));
    // Folders and file names use the task's name, never its path (which would leave the
    // output folder).
    let key = &s.runs()[0];
    assert!(key.dir().starts_with("eval_spec_pan"), "{:?}", key.dir());
    assert_eq!(dexforge_eval::spec::task_name(&task), "eval_spec_pan");
}

#[test]
fn a_second_run_on_one_output_folder_is_refused_naming_the_first() {
    let s = spec(
        "tasks = [\"door\"]\nseeds = [1]\ntrain_steps = 20\neval_every = 10\nrollouts = 1\nhorizon = 10\n[[encoders]]\nname = \"state\"\n[demos]\nn = 1\n",
    );
    let out = tmp("locked");
    std::fs::create_dir_all(&out).unwrap();
    // A lock file left by a process that is gone is taken over.
    let lock = out.join(dexforge_eval::runner::LOCK_FILE);
    std::fs::write(&lock, "process 4000000 on elsewhere (dexforge eval run)").unwrap();
    let (at_eval, go_on) = (std::sync::mpsc::channel(), std::sync::mpsc::channel::<()>());
    let first = {
        let (s, out) = (s.clone(), out.clone());
        let (tell, wait) = (at_eval.0, go_on.1);
        std::thread::spawn(move || {
            run(&s, &out, &mut |e| {
                if let Event::Evaluated { .. } = e {
                    let _ = tell.send(());
                    let _ = wait.recv();
                }
            })
        })
    };
    at_eval.1.recv().unwrap();
    let holder = std::fs::read_to_string(&lock).unwrap();
    let me = format!("process {} on ", std::process::id());
    assert!(holder.starts_with(&me), "{holder}");
    // While the first run holds the folder, a second is refused before it touches the log.
    let e = run(&s, &out, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("in use by") && e.contains(&me), "{e}");
    drop(go_on.0);
    first.join().unwrap().unwrap();
    assert_eq!(log(&out).len(), 2, "one evaluation per 10 steps");
    // Once it has finished, the folder is free again (and nothing is left to run).
    run(&s, &out, &mut |_| {}).unwrap();
    assert_eq!(log(&out).len(), 2);
}

#[test]
fn counts_and_sizes_past_their_bounds_are_refused_naming_the_key() {
    let err = |t: &str| EvalSpec::from_toml(t).unwrap_err().to_string();
    let base = "tasks = [\"door\"]\n[[encoders]]\nname = \"state\"\n";
    let huge = i64::MAX;
    let cases = [
        (format!("train_steps = {huge}\n"), "`train_steps`"),
        (format!("eval_every = {huge}\n"), "`eval_every`"),
        (format!("rollouts = {huge}\n"), "`rollouts`"),
        (format!("horizon = {huge}\n"), "`horizon`"),
        (format!("[demos]\nn = {huge}\n"), "`demos.n`"),
        (format!("[render]\nsize = {huge}\n"), "`render.size`"),
        (
            format!("[dit]\nhidden = {huge}\nheads = 1\n"),
            "`dit.hidden`",
        ),
        (format!("[dit]\nbatch_size = {huge}\n"), "`dit.batch_size`"),
        (format!("[dit]\nchunk = 4\nexecute = 5\n"), "`dit.execute`"),
        ("[dit]\nlr = nan\n".to_string(), "`dit.lr`"),
        ("seeds = [0, 0]\n".to_string(), "seed 0 twice"),
    ];
    for (extra, key) in cases {
        // Top-level keys before the tables, tables after the encoder.
        let text = if extra.starts_with('[') {
            format!("{base}{extra}")
        } else {
            format!("{extra}{base}")
        };
        let e = err(&text);
        assert!(e.contains(key), "{extra}: {e}");
    }
    // A render quality that is not one is refused when the spec is read, naming it.
    let e = err(&format!("{base}[render]\nquality = \"bogus\"\n"));
    assert!(e.contains("bogus") && e.contains("spec:5:"), "{e}");
    // The published protocol's numbers are within bounds.
    spec(&format!("seeds = [0, 1, 2]\ntrain_steps = 20000\n{base}"));
}

#[test]
fn spec_syntax_and_type_errors_name_the_file_line_column_and_key() {
    let d = std::env::temp_dir().join(format!("dexforge-spec-lines-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let base = "tasks = [\"door\"]\n[[encoders]]\nname = \"state\"\n";
    let cases = [
        // An array left open: toml finds it where the next line starts.
        ("seeds = [0, 1\n".to_string(), ":2:1: ", "missing comma"),
        // Past what any integer of the spec holds.
        (
            "train_steps = 18446744073709551616\n".to_string(),
            ":1:15: key 'train_steps': ",
            "",
        ),
        (
            "rollouts = \"many\"\n".to_string(),
            ":1:12: key 'rollouts': ",
            "invalid type",
        ),
        (
            "trian_steps = 3\n".to_string(),
            ":1:1: ",
            "unknown field `trian_steps`",
        ),
        // The probe's case: the file ends inside an array (after the encoder's table).
        (
            String::new(),
            ":4:14: key 'seeds': ",
            "unclosed array, expected `]`",
        ),
    ];
    for (i, (extra, at, what)) in cases.into_iter().enumerate() {
        let path = d.join(format!("s{i}.toml"));
        let text = if extra.is_empty() {
            format!("{base}seeds = [0, 1\n")
        } else {
            format!("{extra}{base}")
        };
        std::fs::write(&path, text).unwrap();
        let e = EvalSpec::from_file(&path).unwrap_err().to_string();
        let want = format!("{}{at}", path.display());
        assert!(
            e.starts_with(&want) && e.contains(what),
            "{extra}: {e} (want {want})"
        );
        assert!(!e.contains('\n'), "one line: {e}");
    }
}

/// The demonstrator's own success (the DAPG policy's, while making door's demonstrations) is
/// reported on a fresh run, on a run that finds the demonstrations made, and as unknown where
/// the dataset carries no tally.
#[test]
fn the_demonstrators_success_is_kept_with_its_demonstrations_and_reported() {
    let text = "tasks = [\"door\"]\nseeds = [0]\ntrain_steps = 10\neval_every = 10\nrollouts = 1\nhorizon = 5\n[demos]\nn = 2\n[[encoders]]\nname = \"state\"\n";
    let generated = |out: &Path| {
        let mut made = false;
        let report = run(&spec(text), out, &mut |e| {
            if let Event::Prepare { what, .. } = e {
                made |= what == "demonstrations";
            }
        })
        .unwrap();
        (report, made)
    };
    let out = tmp("demonstrator");
    let (report, made) = generated(&out);
    assert!(made);
    let d = report.demonstrator("door").unwrap().clone();
    let (attempts, successes) = (d.attempts.unwrap(), d.successes.unwrap());
    assert!(successes == 2 && attempts >= 2, "{d:?}");
    assert_eq!(d.success_rate, Some(successes as f64 / attempts as f64));
    let tally = dexforge_eval::demos::Demonstrator {
        attempts,
        successes,
    };
    assert_eq!(log(&out)[0].demonstrator, Some(tally));
    let dataset = out.join("demos/door-dapg-policy.zarr");
    assert_eq!(
        dexforge_eval::demos::demonstrator(&dataset).unwrap(),
        Some(tally)
    );
    // The results carry it: JSON per task, CSV per evaluation, the table's caption.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["demonstrators"][0]["attempts"], attempts);
    assert_eq!(json["demonstrators"][0]["successes"], successes);
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert!(
        rows[0]
            .ends_with(",demonstrator_attempts,demonstrator_successes,demonstrator_success_rate"),
        "{csv}"
    );
    let rate = successes as f64 / attempts as f64;
    assert!(
        rows[1].ends_with(&format!(",{attempts},{successes},{rate}")),
        "{csv}"
    );
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(
        table.contains(&format!("({successes} of {attempts} attempts)")),
        "{table}"
    );
    assert!(d.legend().contains(&format!("{:.1} %", 100.0 * rate)));

    // Found made in another folder: not generated again, the same tally from its attributes.
    let copied = |name: &str| {
        let to = tmp(name);
        copy_dir(&dataset, &to.join("demos/door-dapg-policy.zarr"));
        to
    };
    let cached = copied("demonstrator-cached");
    let (again, made) = generated(&cached);
    assert!(!made, "the demonstrations were generated again");
    assert_eq!(again.demonstrator("door"), Some(&d));
    assert_eq!(log(&cached)[0].demonstrator, Some(tally));

    // A dataset made before the tally was kept: unknown, and said so; the CSV fields empty.
    let old = copied("demonstrator-old");
    let attrs_path = old.join("demos/door-dapg-policy.zarr/.zattrs");
    let mut attrs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&attrs_path).unwrap()).unwrap();
    attrs
        .as_object_mut()
        .unwrap()
        .remove("demonstrator")
        .unwrap();
    std::fs::write(&attrs_path, attrs.to_string()).unwrap();
    let (unknown, _) = generated(&old);
    let u = unknown.demonstrator("door").unwrap();
    assert_eq!(
        (u.attempts, u.successes, u.success_rate),
        (None, None, None)
    );
    assert!(u.legend().contains("unknown"), "{}", u.legend());
    assert_eq!(log(&old)[0].demonstrator, None);
    let csv = std::fs::read_to_string(old.join("results.csv")).unwrap();
    assert!(csv.lines().nth(1).unwrap().ends_with(",,,"), "{csv}");
    let table = std::fs::read_to_string(old.join("table.md")).unwrap();
    assert!(table.contains("unknown"), "{table}");
    assert!(old.join("curves/door.png").exists());
}

/// `demos.labels = "expert"`: the scripted expert, run alongside the replay, labels each step
/// with its own action. Without noise that is the stored action to the bit (so it saw the
/// states it saw while making the episode); with noise the label leaves out the noise the
/// executed action carried.
#[test]
fn expert_labels_are_the_experts_own_action_at_each_stored_state() {
    use dexforge_eval::demos::{episodes, samples};
    use dexforge_eval::features::FeatureSource;
    use dexforge_eval::spec::RenderSpec;
    let task = "door";
    let dim = dexforge_envs::spec(task).unwrap().obs_dim;
    let source = FeatureSource::State { dim };
    let labelled = |noise: f64, labels: Labels| {
        let s = spec(&format!(
            "tasks = [\"{task}\"]\n[demos]\nn = 2\nsource = \"expert\"\nexpert_noise = {noise}\n[[encoders]]\nname = \"state\"\n"
        ));
        let out = tmp(&format!("labels-{noise}"));
        let (_, eps) = episodes(&s, task, &out, &mut |_, _| {}).unwrap();
        let got = samples(
            task,
            &eps,
            &source,
            "-",
            &RenderSpec::default(),
            labels,
            &mut |_, _| {},
        )
        .unwrap();
        let stored: Vec<f32> = eps
            .iter()
            .flat_map(|e| e.actions.iter().flatten().map(|&x| x as f32))
            .collect();
        (stored, got.actions)
    };
    let (stored, as_stored) = labelled(0.0, Labels::Stored);
    assert_eq!(as_stored, stored);
    let (stored, by_expert) = labelled(0.0, Labels::Expert);
    assert_eq!(
        by_expert, stored,
        "noise off: the expert's labels are its stored actions"
    );
    let (stored, by_expert) = labelled(0.1, Labels::Expert);
    assert_eq!(by_expert.len(), stored.len());
    assert!(by_expert.iter().all(|x| (-1.0..=1.0).contains(x)));
    let rms = (by_expert
        .iter()
        .zip(&stored)
        .map(|(a, b)| ((a - b) as f64).powi(2))
        .sum::<f64>()
        / stored.len() as f64)
        .sqrt();
    // The noise's sigma, less what clipping at the bounds takes off.
    assert!((0.04..=0.11).contains(&rms), "rms label - applied {rms}");
}

#[test]
fn expert_labels_need_a_scripted_expert() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let task = root
        .join("examples/tasks/push_block.toml")
        .display()
        .to_string();
    let text = format!(
        "tasks = [\"{task}\"]\n[demos]\nlabels = \"expert\"\npaths = {{ \"{task}\" = \"b.zarr\" }}\n[[encoders]]\nname = \"state\"\n"
    );
    let e = EvalSpec::from_toml(&text).unwrap_err().to_string();
    assert!(
        e.contains("demos.labels") && e.contains("no scripted expert"),
        "{e}"
    );
    let e = EvalSpec::from_toml(
        "tasks = [\"door\"]\n[demos]\nlabels = \"teacher\"\n[[encoders]]\nname = \"state\"\n",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("teacher") && e.contains("spec:3:"), "{e}");
}

/// A sweep's shared spec names the demonstrations `prepare` made as the spec's own, so its
/// workers train on them as the spec says (for the tool tasks: DART's labels), not as a
/// dataset of the user's.
#[test]
fn prepared_demonstrations_keep_their_sources_settings() {
    let s =
        spec("tasks = [\"pan\"]\nseeds = [0, 1]\n[demos]\nn = 1\n[[encoders]]\nname = \"state\"\n");
    let out = tmp("prepared");
    let shared = dexforge_eval::prepare(&s, &out, &mut |_| {}).unwrap();
    assert!(shared.demos.paths.is_empty());
    assert_eq!(
        shared.demos.prepared["pan"],
        out.join("demos/pan-whole-noise0.1.zarr")
    );
    assert_eq!(shared.demos.for_task("pan"), s.demos.for_task("pan"));
    assert_eq!(shared.demos.for_task("pan").labels, Labels::Expert);
    // Through the workers' spec files and back.
    let text = toml::to_string(&shared).unwrap();
    assert_eq!(spec(&text), shared);
    for (_, one) in shared.split() {
        assert_eq!(one.demos.prepared, shared.demos.prepared);
    }
    // Found made: the run reads them and does not make them again.
    let made = std::fs::metadata(&shared.demos.prepared["pan"])
        .unwrap()
        .modified()
        .unwrap();
    let again = dexforge_eval::prepare(&shared, &out, &mut |_| {}).unwrap();
    assert_eq!(again.demos.prepared, shared.demos.prepared);
    let now = std::fs::metadata(&shared.demos.prepared["pan"])
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(made, now);
}

/// The example specs the docs and BENCHMARKS.md give as commands are specs this version reads.
#[test]
fn every_example_spec_parses() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/eval");
    let mut read = 0;
    for entry in std::fs::read_dir(&root).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            EvalSpec::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            read += 1;
        }
    }
    assert!(read >= 9, "{read} specs in {}", root.display());
    let tools = EvalSpec::from_file(&root.join("bc-state-tools.toml")).unwrap();
    assert_eq!(tools.tasks, ["pan", "brush", "drill", "iron"]);
    let pan = EvalSpec::from_file(&root.join("bc-state-pan.toml")).unwrap();
    assert_eq!(pan.demos.for_task("pan").kind, DemoKind::Expert);
}

/// `mlp_actions`: the MLP trains on the actions themselves (the harness's) unless the spec
/// asks for `standard` or, unset, the task's default is `standard` (iron and the twin's
/// sponge); then the map is applied when the policy acts (an untrained policy, whose output
/// layer starts near 0, acts near the demonstrations' mean action). It is refused with the
/// DiT.
#[test]
fn standardised_actions_are_mapped_back_when_the_policy_acts() {
    use dexforge_eval::demos::Samples;
    use dexforge_eval::policy::Trainer;
    use dexforge_eval::spec::ActionScaling;
    let base = "tasks = [\"orca-bottle\"]\nseeds = [0]\n[[encoders]]\nname = \"state\"\n";
    let default = spec(base);
    assert_eq!(default.mlp_actions, None);
    let per_task = |s: &EvalSpec| {
        [
            "door",
            "pan",
            "brush",
            "drill",
            "iron",
            "orca-bottle",
            "orca-sponge",
            "orca-pan",
        ]
        .map(|t| s.mlp_actions_for(t) == ActionScaling::Standard)
    };
    assert_eq!(
        per_task(&default),
        [false, false, false, false, true, false, true, true]
    );
    let standard = spec(&format!("mlp_actions = \"standard\"\n{base}"));
    assert_eq!(per_task(&standard), [true; 8]);
    let raw = spec(&format!("mlp_actions = \"raw\"\n{base}"));
    assert_eq!(per_task(&raw), [false; 8]);
    // With the DiT the default applies to no task, and the raw setting is accepted.
    spec(&format!("policy = \"dit\"\nmlp_actions = \"raw\"\n{base}"));
    spec(&format!("policy = \"dit\"\n{base}"));
    let e = EvalSpec::from_toml(&format!(
        "policy = \"dit\"\nmlp_actions = \"standard\"\n{base}"
    ))
    .unwrap_err()
    .to_string();
    assert!(e.contains("`mlp_actions` is for `policy = \"mlp\"`"), "{e}");

    // Two actions in metres round (0.31, -0.23) m, varying by centimetres.
    let n = 64;
    let samples = Samples {
        dim: 2,
        proprio_dim: 1,
        action_dim: 2,
        features: (0..2 * n).map(|i| (i % 7) as f32).collect(),
        proprio: (0..n).map(|i| (i % 5) as f32).collect(),
        actions: (0..n)
            .flat_map(|i| [0.3 + 0.01 * (i % 3) as f32, -0.2 - 0.02 * (i % 4) as f32])
            .collect(),
        episode_ends: vec![n],
    };
    let first_action = |s: &EvalSpec, task: &str| {
        let t = Trainer::new(s, task, &samples, 0).unwrap();
        t.actor(1, 0).act(&[0], &[1.0, 2.0], &[3.0]).unwrap()
    };
    let near_mean = |a: &[f32]| (a[0] - 0.31).abs() < 0.01 && (a[1] + 0.23).abs() < 0.01;
    let a = first_action(&standard, "orca-bottle");
    assert!(near_mean(&a), "{a:?}");
    let a = first_action(&default, "orca-sponge");
    assert!(near_mean(&a), "the sponge's default: {a:?}");
    for (s, task) in [(&default, "orca-bottle"), (&raw, "orca-sponge")] {
        let a = first_action(s, task);
        assert!(a.iter().all(|x| x.abs() < 0.01), "{task}: {a:?}");
    }
}
