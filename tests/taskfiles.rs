//! Task files: the shipped tool-task files reproduce the tool tasks' Rust references
//! (`envs/tests/tool_references/`) bit for bit, and
//! broken files are refused with the file, line and key of what is wrong.

use dexforge_envs::Env;
use dexforge_envs::registry::{self, TaskEntry};
use dexforge_envs::rng::Rng;
use dexforge_envs::tool_references as tools;

/// The Rust definitions of the tool tasks, registered under `<name>-rust`.
fn rust_entry(name: &str) -> &'static TaskEntry {
    let rust = format!("{name}-rust");
    if let Ok(e) = registry::get(&rust) {
        return e;
    }
    let mut e = match name {
        "pan" => tools::pan::entry(),
        "brush" => tools::brush::entry(),
        "drill" => tools::drill::entry(),
        "iron" => tools::iron::entry(),
        _ => unreachable!(),
    };
    e.spec.name = Box::leak(rust.into_boxed_str());
    // Another test thread may have registered it meanwhile.
    registry::register(e)
        .or_else(|_| registry::get(&format!("{name}-rust")))
        .unwrap()
}

/// Steps both environments with the same actions and asserts every step agrees exactly:
/// observation, qpos, qvel, reward, each sub-condition, goal, success and the episode state.
fn lockstep(
    file: &mut Env,
    rust: &mut Env,
    actions: impl Fn(&Env, usize) -> Vec<f64>,
    steps: usize,
    what: &str,
) -> usize {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut goals = 0;
    let mut success_at = None;
    for t in 0..steps {
        let a = actions(rust, t);
        let (sf, sr) = (file.step(&a).unwrap(), rust.step(&a).unwrap());
        assert_eq!(
            bits(&sf.obs),
            bits(&sr.obs),
            "{what}: observation at step {t}"
        );
        assert_eq!(
            bits(file.data().qpos()),
            bits(rust.data().qpos()),
            "{what}: qpos at step {t}"
        );
        assert_eq!(
            bits(file.data().qvel()),
            bits(rust.data().qvel()),
            "{what}: qvel at step {t}"
        );
        assert_eq!(
            sf.reward.to_bits(),
            sr.reward.to_bits(),
            "{what}: reward at step {t}"
        );
        let conds = |s: &dexforge_envs::Step| {
            s.info
                .conditions
                .iter()
                .map(|c| (c.name, c.holds, c.value.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(conds(&sf), conds(&sr), "{what}: conditions at step {t}");
        assert_eq!(
            (
                sf.info.goal_achieved,
                sf.info.goal_steps,
                sf.info.success,
                sf.info.terminated,
                sf.info.truncated
            ),
            (
                sr.info.goal_achieved,
                sr.info.goal_steps,
                sr.info.success,
                sr.info.terminated,
                sr.info.truncated
            ),
            "{what}: episode flags at step {t}"
        );
        assert_eq!(
            file.get_state(),
            rust.get_state(),
            "{what}: episode state at step {t}"
        );
        goals += sr.info.goal_achieved as usize;
        // Ten steps past success are enough to see the rule stay consistent.
        if sr.info.terminated
            || sr.info.truncated
            || sr.info.goal_steps >= first_success(sr.info.success, &mut success_at, t)
        {
            break;
        }
    }
    goals
}

/// A goal count that ends the run ten steps after the first successful step.
fn first_success(success: bool, at: &mut Option<usize>, t: usize) -> usize {
    if success && at.is_none() {
        *at = Some(t);
    }
    match at {
        Some(s) if t >= *s + 10 => 0,
        _ => usize::MAX,
    }
}

#[test]
fn shipped_tool_task_files_match_the_rust_tasks_bit_for_bit() {
    for name in ["pan", "brush", "drill", "iron"] {
        let rust = rust_entry(name);
        let file = registry::get(name).unwrap();
        let mut spec = rust.spec.clone();
        spec.name = name;
        assert_eq!(file.spec, spec, "{name}: the task's numbers");
        assert_eq!(
            (file.scene)().unwrap().to_xml(),
            (rust.scene)().unwrap().to_xml(),
            "{name}: the scene"
        );
        // Random actions with the default action noise, then the scripted expert's actions
        // (which reach the goal), each from a few seeds.
        for seed in [0, 1] {
            let (mut f, mut r) = (Env::new(name).unwrap(), Env::new(rust.spec.name).unwrap());
            let (of, or) = (f.reset(seed).to_vec(), r.reset(seed).to_vec());
            assert_eq!(of, or, "{name} seed {seed}: reset");
            let names = f.observation_names().unwrap();
            assert_eq!(
                names.len(),
                of.len(),
                "{name}: one name per observation value"
            );
            assert_eq!(
                Some(names),
                r.observation_names(),
                "{name}: observation names"
            );
            let noise = std::cell::RefCell::new(Rng::new(100 + seed));
            lockstep(
                &mut f,
                &mut r,
                |_, _| {
                    (0..30)
                        .map(|_| noise.borrow_mut().uniform(-1.0, 1.0))
                        .collect()
                },
                150,
                &format!("{name} seed {seed} random"),
            );
        }
        let mut reached = 0;
        for seed in 0..4 {
            if reached > 0 {
                break;
            }
            let (mut f, mut r) = (Env::new(name).unwrap(), Env::new(rust.spec.name).unwrap());
            f.reset(seed);
            r.reset(seed);
            let expert =
                std::cell::RefCell::new(dexforge_demos::expert_for(name, &r).unwrap().unwrap());
            expert.borrow_mut().reset(&r).unwrap();
            reached += lockstep(
                &mut f,
                &mut r,
                |env, _| expert.borrow_mut().act(env).unwrap(),
                750,
                &format!("{name} seed {seed} expert"),
            );
        }
        eprintln!("{name}: identical on every step; goal reached on {reached} expert steps");
        assert!(
            reached > 0,
            "{name}: the expert episodes never reach the goal, so the rule was not exercised"
        );
    }
}

/// The starting file of `task new`, named `name`, with `edits` (old, new) applied; written
/// into a scratch folder. Returns the path and the text.
fn crafted(name: &str, edits: &[(&str, &str)]) -> (std::path::PathBuf, String) {
    let mut text = dexforge_envs::taskfile::template::starting_file(name);
    for (old, new) in edits {
        assert!(text.contains(old), "the starting file has no '{old}'");
        text = text.replacen(old, new, 1);
    }
    let dir = dexforge_tests::scratch(&format!("taskfile-{name}"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, &text).unwrap();
    (path, text)
}

/// The 1-based line of the first line of `text` containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .expect("in the file")
        + 1
}

/// The load error of a crafted file.
fn load_error(path: &std::path::Path) -> String {
    Env::new(path.to_str().unwrap())
        .err()
        .expect("refused")
        .to_string()
}

fn check(path: &std::path::Path) -> dexforge_envs::taskfile::check::CheckReport {
    check_with_sheet(path, None)
}

fn check_with_sheet(
    path: &std::path::Path,
    sheet: Option<std::path::PathBuf>,
) -> dexforge_envs::taskfile::check::CheckReport {
    let options = dexforge_envs::taskfile::check::CheckOptions {
        seeds: Some(2),
        sheet,
        cost_steps: 0,
    };
    dexforge_envs::taskfile::check::check_task(path.to_str().unwrap(), &options).unwrap()
}

/// A PNG's width, height and RGB bytes.
fn read_png(path: &std::path::Path) -> (usize, usize, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let frame = reader.next_frame(&mut buf).unwrap();
    assert_eq!(frame.color_type, png::ColorType::Rgb);
    buf.truncate(frame.buffer_size());
    (frame.width as usize, frame.height as usize, buf)
}

#[test]
fn the_starting_file_passes_its_check_and_runs_like_a_builtin_task() {
    let (path, _) = crafted("starter", &[]);
    let report = check(&path);
    assert!(report.failures.is_empty(), "{:#?}", report.lines);
    let mut env = Env::new(path.to_str().unwrap()).unwrap();
    assert_eq!(env.spec().name, "starter");
    assert_eq!(env.spec().family, dexforge_envs::Family::User);
    env.reset(3);
    let step = env.step(&[0.0; 30]).unwrap();
    let names: Vec<&str> = step.info.conditions.iter().map(|c| c.name).collect();
    assert_eq!(names, ["cup_over_saucer", "cup_on_saucer", "cup_upright"]);
    // The same file again is the same task; a batch of it steps like a built-in one.
    assert_eq!(
        registry::get(path.to_str().unwrap()).unwrap().spec.name,
        "starter"
    );
    let mut batch = dexforge_envs::Batch::new(path.to_str().unwrap(), 2, None).unwrap();
    batch.reset(0);
    batch.step(&[0.0; 60]).unwrap();
}

#[test]
fn check_fails_a_floating_object_with_its_line() {
    let (path, text) = crafted(
        "floating",
        &[("pos = [-0.1, -0.05, 0.0]", "pos = [-0.1, -0.05, 0.15]")],
    );
    let report = check(&path);
    let line = line_of(&text, "asset = \"cup\"");
    let hit = report
        .failures
        .iter()
        .find(|f| f.contains("does not stay where it is put"))
        .unwrap_or_else(|| panic!("{:#?}", report.lines));
    assert!(
        hit.starts_with(&format!("{}:{line}:", path.display())) && hit.contains("object 'cup'"),
        "{hit}"
    );
}

#[test]
fn check_fails_a_rule_true_at_reset() {
    // The saucer where the cup already stands, and no randomisation to move it off.
    let (path, text) = crafted(
        "solved",
        &[
            ("pos = [0.12, 0.1, 0.0]", "pos = [-0.1, -0.05, 0.0]"),
            ("randomise = { xy = 0.05, yaw_deg = 30 }", ""),
        ],
    );
    let report = check(&path);
    let hit = report
        .failures
        .iter()
        .find(|f| f.contains("already holds at reset"))
        .unwrap_or_else(|| panic!("{:#?}", report.lines));
    let line = line_of(&text, "[success]");
    assert!(
        hit.contains(&format!(":{line}:")) && hit.contains("success"),
        "{hit}"
    );
}

#[test]
fn check_fails_an_unreachable_site() {
    let (path, text) = crafted(
        "unreachable",
        &[(
            "# Episode success:",
            "[[site]]\nname = \"far\"\npos = [0.0, 1.5, 0.3]\n\n[[condition]]\nname = \"palm_at_far\"\ndistance = { a = \"S_grasp\", b = \"far\", below = 0.05 }\n\n# Episode success:",
        )],
    );
    let report = check(&path);
    let hit = report
        .failures
        .iter()
        .find(|f| f.contains("the hand cannot reach it"))
        .unwrap_or_else(|| panic!("{:#?}", report.lines));
    let line = line_of(&text, "name = \"palm_at_far\"");
    assert!(
        hit.contains(&format!(":{line}:")) && hit.contains("condition 'palm_at_far'"),
        "{hit}"
    );
}

#[test]
fn broken_files_are_refused_with_their_line_and_key() {
    let cases: [(&str, (&str, &str), &str, &str); 7] = [
        (
            "wrong-type",
            ("horizon = 400", "horizon = \"long\""),
            "horizon = \"long\"",
            "key 'horizon': invalid type: string \"long\"",
        ),
        (
            "misspelt",
            (
                "distance = { a = \"body:cup\"",
                "distanse = { a = \"body:cup\"",
            ),
            "distanse",
            "unknown field `distanse`",
        ),
        (
            "unknown-site",
            ("b = \"saucer_center\", axes", "b = \"saucer_centre\", axes"),
            "saucer_centre",
            "condition 'cup_over_saucer': distance.b: the scene has no site 'saucer_centre'",
        ),
        (
            "negative-size",
            ("size = 0.05", "size = -0.05"),
            "size = -0.05",
            "site 'saucer_center': size: must be a finite number >= 0, got -0.05",
        ),
        (
            "negative-threshold",
            ("below = 0.03", "below = -0.03"),
            "below = -0.03",
            "condition 'cup_over_saucer': distance.below: must be a finite number >= 0",
        ),
        (
            "missing-mesh",
            ("asset = \"cup\"", "mesh = \"no_such_cup.stl\""),
            "no_such_cup.stl",
            "mesh: ",
        ),
        (
            "unknown-param",
            ("params = { radius = 0.035", "params = { radiu = 0.035"),
            "radiu = 0.035",
            "asset 'cup' has no parameter 'radiu'",
        ),
    ];
    for (name, (old, new), at, what) in cases {
        let (path, text) = crafted(name, &[(old, new)]);
        let e = load_error(&path);
        let line = line_of(&text, at);
        assert!(
            e.starts_with(&format!("{}:{line}:", path.display())) && e.contains(what),
            "{name}: expected line {line} and '{what}', got: {e}"
        );
        assert!(
            registry::get(name).is_err(),
            "{name}: a refused file is not registered"
        );
    }
}

#[test]
fn task_check_passes_on_the_shipped_tool_task_files() {
    for name in ["pan", "brush", "drill", "iron"] {
        let options = dexforge_envs::taskfile::check::CheckOptions {
            seeds: Some(3),
            sheet: None,
            cost_steps: 0,
        };
        let report = dexforge_envs::taskfile::check::check_task(name, &options).unwrap();
        assert!(report.failures.is_empty(), "{name}: {:#?}", report.lines);
    }
}

#[test]
fn a_user_mesh_is_decomposed_and_placed_like_a_builtin_asset() {
    // A puck as a user's mesh (binary STL), in millimetres, scaled to metres.
    let puck = dexforge_assets::mesh::Mesh::cylinder(30.0, 0.0, 20.0, 24);
    let (path, env) = mesh_task("mesh-puck", "puck.stl", &puck.to_stl(), "").unwrap();
    let (mass, _) = mass_and_inertia(&env, "cup");
    // The convex parts cover the solid, a little generously.
    let expected = 800.0 * puck.volume() * 1e-9;
    assert!(
        (mass / expected - 1.0).abs() < 0.1,
        "mass {mass} kg, the solid's {expected} kg"
    );
    let report = check(&path);
    assert!(report.failures.is_empty(), "{:#?}", report.lines);
}

#[test]
fn composed_predicates_count_hold_and_remember() {
    let extra = r#"[[condition]]
name = "upright_3_steps"
held = { steps = 3, of = { condition = "cup_upright" } }

[[condition]]
name = "touched_table"
once = { contact = { a = "body:cup", b = "body:table" } }

[[condition]]
name = "upright_or_over"
any = [{ condition = "cup_upright" }, { condition = "cup_over_saucer" }]

[[condition]]
name = "not_over_and_low"
all = [{ not = { condition = "cup_over_saucer" } }, { in_box = { point = "body:cup", origin = "saucer_center", min = [-inf, -inf, -0.01], max = [inf, inf, 0.01] } }]

# Episode success:"#;
    let (path, _) = crafted("composed", &[("# Episode success:", extra)]);
    let mut env = Env::new(path.to_str().unwrap()).unwrap();
    env.set_action_noise(0.0).unwrap();
    env.reset(0);
    let mut away = vec![0.0; 30];
    away[1] = 1.0;
    away[2] = -1.0;
    for t in 1..=4 {
        let step = env.step(&away).unwrap();
        let c = |n: &str| {
            let c = step.info.conditions.iter().find(|c| c.name == n).unwrap();
            (c.holds, c.value)
        };
        // Standing upright on the table, away from the saucer.
        assert!(c("cup_upright").0);
        assert!(!c("cup_over_saucer").0);
        assert_eq!(c("upright_3_steps"), (t >= 3, t as f64), "step {t}");
        assert_eq!(c("touched_table"), (true, 1.0));
        assert_eq!(c("upright_or_over"), (true, 1.0));
        assert_eq!(c("not_over_and_low"), (true, 2.0));
        assert!(!step.info.goal_achieved);
    }
    // The memory of `held` and `once` travels with the episode state.
    let state = env.get_state();
    assert_eq!(state.task_memory, vec![4.0, 1.0]);
}

#[test]
fn the_fixed_base_variant_has_the_hand_actuators_only() {
    let (path, _) = crafted(
        "fixed-base",
        &[
            ("base = \"free\"", "base = \"fixed\""),
            ("{ qpos = [0, 30] }", "{ qpos = [0, 24] }"),
        ],
    );
    let mut env = Env::new(path.to_str().unwrap()).unwrap();
    assert_eq!((env.spec().action_dim, env.spec().proprio_dim), (24, 24));
    assert_eq!(env.model().ffi().nu, 24);
    env.reset(0);
    env.step(&[0.5; 24]).unwrap();
    let report = check(&path);
    assert!(report.failures.is_empty(), "{:#?}", report.lines);
}

/// The starting file with its cup replaced by a user mesh (`mesh`, its path as the file gives
/// it; millimetres, 800 kg/m^3) and `extra` lines after it.
fn mesh_file(name: &str, mesh: &str, extra: &str) -> std::path::PathBuf {
    let object = format!("name = \"cup\"\nmesh = \"{mesh}\"\nscale = 0.001\ndensity = 800{extra}");
    let (path, text) = crafted(
        name,
        &[(
            "asset = \"cup\"\nparams = { radius = 0.035, height = 0.08 }",
            &object,
        )],
    );
    // The starting file's cup_mouth is the cup asset's; a user's mesh has no sites.
    std::fs::write(&path, text.replace("\"cup_mouth\"", "\"body:cup\"")).unwrap();
    path
}

/// [`mesh_file`] with the mesh `file` (`bytes`) written beside it: its path and the task's
/// env, or the load error.
fn mesh_task(
    name: &str,
    file: &str,
    bytes: &[u8],
    extra: &str,
) -> Result<(std::path::PathBuf, Env), String> {
    let path = mesh_file(name, file, extra);
    std::fs::write(path.with_file_name(file), bytes).unwrap();
    let env = Env::new(path.to_str().unwrap()).map_err(|e| e.to_string())?;
    Ok((path, env))
}

/// The id of a body of the env's model.
fn body_id(env: &Env, body: &str) -> usize {
    env.model()
        .name_to_id(
            dexforge_mjcf::mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY,
            body,
        )
        .unwrap()
}

/// The mass and diagonal inertia of a body of the env's model.
fn mass_and_inertia(env: &Env, body: &str) -> (f64, [f64; 3]) {
    let b = body_id(env, body);
    (env.model().body_mass()[b], env.model().body_inertia()[b])
}

#[test]
fn ascii_stl_and_obj_meshes_give_the_mass_properties_of_binary_stl() {
    let puck = dexforge_assets::mesh::Mesh::cylinder(30.0, 0.0, 20.0, 24);
    let mass = |name: &str, file: &str, bytes: &[u8]| {
        mass_and_inertia(&mesh_task(name, file, bytes, "").unwrap().1, "cup")
    };
    let binary = mass("puck-binary", "puck.stl", &puck.to_stl());
    let ascii = puck.to_ascii_stl("puck");
    assert_eq!(mass("puck-ascii", "puck.stl", ascii.as_bytes()), binary);
    // The OBJ an exporter writes of the same solid: the binary file's vertices (f32) and
    // triangles.
    let stored = dexforge_assets::mesh::Mesh::from_stl(&puck.to_stl()).unwrap();
    let obj = stored.to_obj();
    assert_eq!(mass("puck-obj", "puck.obj", obj.as_bytes()), binary);
}

#[test]
fn a_mesh_path_outside_the_task_files_folder_is_refused_without_its_bytes() {
    // A folder beside the task's, not below it, holding what /etc/shadow would.
    let outside = dexforge_tests::scratch("taskfile-outside");
    let secret = "root:$6$hunter2$Zq:19700:0:99999:7:::\n".repeat(40);
    std::fs::write(outside.join("shadow.stl"), &secret).unwrap();
    let puck = dexforge_assets::mesh::Mesh::cylinder(30.0, 0.0, 20.0, 24);
    std::fs::write(outside.join("puck.stl"), puck.to_stl()).unwrap();
    let up = format!("../{}", outside.file_name().unwrap().to_str().unwrap());
    let task = |name: &str, mesh: &str| {
        let path = mesh_file(name, mesh, "");
        let link = path.with_file_name("link.stl");
        std::os::unix::fs::symlink(outside.join("shadow.stl"), &link).unwrap();
        std::os::unix::fs::symlink(outside.join("puck.stl"), link.with_file_name("puck.stl"))
            .unwrap();
        path
    };
    let abs = outside.join("shadow.stl").display().to_string();
    for (name, mesh) in [
        ("outside-absolute", abs.as_str()),
        ("outside-up", &format!("{up}/shadow.stl")),
        ("outside-link", "link.stl"),
        ("outside-missing", &format!("{up}/missing.stl")),
    ] {
        let e = load_error(&task(name, mesh));
        assert!(
            e.contains("object 'cup': mesh")
                && e.contains("is not a file of the task file's folder")
                && e.contains("--allow-assets"),
            "{name}: {e}"
        );
        for leak in ["hunter2", "root:", "triangles", &secret.len().to_string()] {
            assert!(!e.contains(leak), "{name} shows '{leak}': {e}");
        }
    }
    // Allowed, the folder's meshes are read, through a link too.
    dexforge_envs::taskfile::allow_assets_under(&outside).unwrap();
    Env::new(
        task("allowed-up", &format!("{up}/puck.stl"))
            .to_str()
            .unwrap(),
    )
    .unwrap();
    Env::new(task("allowed-link", "puck.stl").to_str().unwrap()).unwrap();
}

#[test]
fn a_convex_cube_keeps_one_hull_and_decompose_says_how_to_split() {
    // A 40 mm cube (V-HACD alone splits it into several hulls) and an L-shaped bar.
    let cube = dexforge_assets::mesh::Mesh::cuboid([20.0; 3]).translated([0.0, 0.0, 20.0]);
    let outline = [
        [0.0, 0.0],
        [60.0, 0.0],
        [60.0, 20.0],
        [20.0, 20.0],
        [20.0, 60.0],
        [0.0, 60.0],
    ];
    let bar = dexforge_assets::mesh::Mesh::prism(&outline, 0.0, 20.0);
    let hulls = |name: &str, mesh: &dexforge_assets::mesh::Mesh, extra: &str| {
        let (_, env) = mesh_task(name, "part.stl", &mesh.to_stl(), extra)?;
        Ok::<_, String>(env.model().body_geomnum()[body_id(&env, "cup")] as usize)
    };
    assert_eq!(hulls("cube-auto", &cube, "").unwrap(), 1);
    assert_eq!(
        hulls("cube-auto-named", &cube, "\ndecompose = \"auto\"").unwrap(),
        1
    );
    assert!(hulls("cube-vhacd", &cube, "\ndecompose = \"vhacd\"").unwrap() > 1);
    let (_, env) = mesh_task("cube-mass", "part.stl", &cube.to_stl(), "").unwrap();
    let (mass, _) = mass_and_inertia(&env, "cup");
    assert!((mass - 800.0 * 0.04f64.powi(3)).abs() < 1e-9, "{mass}");
    assert!(hulls("bar-auto", &bar, "").unwrap() >= 2);
    assert_eq!(hulls("bar-at-most-2", &bar, "\ndecompose = 2").unwrap(), 2);
    assert_eq!(hulls("bar-whole", &bar, "\ndecompose = false").unwrap(), 1);
    for (name, extra, want) in [
        (
            "bar-zero",
            "\ndecompose = 0",
            "decompose: at most 0 hulls: give at least 1",
        ),
        (
            "bar-true",
            "\ndecompose = true",
            "decompose: unknown method 'true'; known: \"auto\"",
        ),
        (
            "bar-hull",
            "\ndecompose = \"hull\"",
            "decompose: unknown method 'hull'",
        ),
    ] {
        let e = hulls(name, &bar, extra).unwrap_err();
        assert!(e.contains(want), "{name}: {e}");
    }
}

#[test]
fn the_starting_file_names_its_task_and_reset_gives_the_conditions() {
    let (path, _) = crafted("mug-on-plate", &[]);
    let mut env = Env::new(path.to_str().unwrap()).unwrap();
    assert!(
        env.spec().summary.starts_with("mug-on-plate: "),
        "{}",
        env.spec().summary
    );
    env.reset(0);
    let info = env.info();
    let names: Vec<&str> = info.conditions.iter().map(|c| c.name).collect();
    assert_eq!(names, ["cup_over_saucer", "cup_on_saucer", "cup_upright"]);
    assert!(!info.goal_achieved && info.goal_steps == 0 && info.steps == 0);
    // Evaluated at reset, the conditions are not counted as a step.
    assert_eq!(env.info().conditions, info.conditions);
    let step = env.step(&[0.0; 30]).unwrap();
    assert_eq!(step.info.steps, 1);
    // A misspelt body is refused listing the scene's bodies.
    let text = std::fs::read_to_string(&path).unwrap();
    let path = path.with_file_name("bodies.toml");
    std::fs::write(&path, text.replace("body = \"cup\"", "body = \"cupp\"")).unwrap();
    let e = load_error(&path);
    assert!(
        e.contains("the scene has no body 'cupp'; its bodies: "),
        "{e}"
    );
}

#[test]
fn a_box_site_compiles_with_its_type_and_size_and_renders() {
    use dexforge_envs::render::RenderOptions;
    // A red slab, 12 cm by 4 cm, on the table under the top camera; the sphere site as it was.
    let (path, _) = crafted(
        "box-site",
        &[(
            "name = \"saucer_center\"\npos = [0.12, 0.1, 0.0]\nsize = 0.05",
            "name = \"saucer_center\"\npos = [0.12, 0.1, 0.0]\nsize = 0.05\n\n\
             [[site]]\nname = \"goal_box\"\npos = [0.0, 0.05, 0.01]\ntype = \"box\"\n\
             size = [0.06, 0.02, 0.01]\nrgba = [1.0, 0.0, 0.0, 1.0]",
        )],
    );
    let mut env = Env::new(path.to_str().unwrap()).unwrap();
    let m = env.model();
    let site = |name: &str| {
        m.name_to_id(
            dexforge_mjcf::mujoco_rs::prelude::MjtObjBase::mjOBJ_SITE,
            name,
        )
        .unwrap()
    };
    let (b, sphere) = (site("goal_box"), site("saucer_center"));
    let box_type = dexforge_mjcf::mujoco_rs::prelude::MjtGeom::mjGEOM_BOX as i32;
    let sphere_type = dexforge_mjcf::mujoco_rs::prelude::MjtGeom::mjGEOM_SPHERE as i32;
    assert_eq!(m.site_type()[b] as i32, box_type);
    assert_eq!(m.site_size()[b], [0.06, 0.02, 0.01]);
    assert_eq!(m.site_type()[sphere] as i32, sphere_type);
    assert_eq!(m.site_size()[sphere][0], 0.05);
    // The pixels the site changes, against the same task without it (the same reset).
    let (plain, _) = crafted("no-box-site", &[]);
    let mut images = [&mut env, &mut Env::new(plain.to_str().unwrap()).unwrap()].map(|e| {
        e.reset(0);
        e.render("top", 160, 160, RenderOptions::default()).unwrap()
    });
    images[0].save_png(path.with_file_name("top.png")).unwrap();
    let [img, without] = &mut images;
    let red: Vec<(usize, usize)> = (0..img.height)
        .flat_map(|y| (0..img.width).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let i = 3 * (y * img.width + x);
            let (p, q) = (&img.rgb[i..i + 3], &without.rgb[i..i + 3]);
            p != q && p[0] > 100 && p[0] > 2 * p[1].max(p[2])
        })
        .collect();
    assert!(red.len() > 30, "{} red pixels", red.len());
    let span = |k: fn(&(usize, usize)) -> usize| {
        red.iter().map(k).max().unwrap() - red.iter().map(k).min().unwrap() + 1
    };
    // (The camera looks straight down: which image axis is x is the camera's choice.)
    let (w, h) = (span(|p| p.0), span(|p| p.1));
    let (w, h) = (w.max(h), w.min(h));
    assert!(w > 2 * h && w < 4 * h, "{w} x {h} pixels");
    assert!(
        red.len() as f64 > 0.8 * (w * h) as f64,
        "{} of {w} x {h}",
        red.len()
    );
    // Sizes that do not fit the type are refused with the key.
    let (path, _) = crafted(
        "box-site-bad",
        &[("size = 0.05", "size = 0.05\ntype = \"capsule\"")],
    );
    let e = load_error(&path);
    assert!(
        e.contains("site 'saucer_center': size: a capsule site's size is [radius, half length] (2 numbers), got 1 numbers"),
        "{e}"
    );
}

#[test]
fn an_edited_task_file_is_loaded_again_and_a_clashing_name_names_its_file() {
    let dir = std::env::temp_dir().join(format!("dexforge-reload-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("reload.toml");
    let text = dexforge_envs::taskfile::template::starting_file("reload-me");
    std::fs::write(&path, &text).unwrap();
    let first = Env::new(path.to_str().unwrap()).unwrap();
    assert_eq!(first.spec().horizon, 400);
    // Unchanged: the same entry.
    assert!(std::ptr::eq(
        Env::new(path.to_str().unwrap()).unwrap().spec(),
        first.spec()
    ));
    // Edited in place: the new version, under the same name; the earlier env keeps its own.
    std::fs::write(&path, text.replace("horizon = 400", "horizon = 123")).unwrap();
    let edited = Env::new(path.to_str().unwrap()).unwrap();
    assert_eq!(edited.spec().horizon, 123);
    assert_eq!(first.spec().horizon, 400);
    assert_eq!(Env::new("reload-me").unwrap().spec().horizon, 123);
    // Another file with the same name: refused, naming the file that holds it.
    let other = dir.join("other.toml");
    std::fs::write(&other, text.replace("horizon = 400", "horizon = 50")).unwrap();
    let e = Env::new(other.to_str().unwrap()).err().unwrap().to_string();
    assert!(
        e.contains("task name 'reload-me' is already taken by the task file")
            && e.contains("reload.toml"),
        "{e}"
    );
    // A built-in task's name: refused as such.
    let door = dir.join("door.toml");
    std::fs::write(
        &door,
        dexforge_envs::taskfile::template::starting_file("door"),
    )
    .unwrap();
    let e = Env::new(door.to_str().unwrap()).err().unwrap().to_string();
    assert!(e.contains("task name 'door' is a built-in task's"), "{e}");
}

#[test]
fn check_fails_goal_configurations_that_cannot_hold_at_rest() {
    // The goal square off the table: the cup put there falls.
    let (path, _) = crafted(
        "offtable",
        &[(
            "pos = [0.12, 0.1, 0.0]\nsize = 0.05",
            "pos = [1.2, 0.1, 0.0]\nsize = 0.05",
        )],
    );
    let sheet = path.with_extension("sheet.png");
    let report = check_with_sheet(&path, Some(sheet.clone()));
    let hit = failure_with(&report, "does not hold at rest");
    assert!(
        hit.contains("check.goal")
            && hit.contains("cup moved")
            && hit.contains("height -")
            && hit.contains(": falls"),
        "{hit}"
    );
    // The contact sheet: a row per seed, then the settled goal configuration labelled with
    // the reason.
    let line = sheet_line(&report);
    assert!(
        line.contains("rows: seeds 0..2; row 3: the last goal configuration after its steps at rest, cup falls;"),
        "{line}"
    );
    let (w, h, rgb) = read_png(&sheet);
    let size = 160;
    assert_eq!((w % size, h), (0, 3 * size), "{line}");
    let rows: Vec<&[u8]> = rgb.chunks(w * size * 3).collect();
    // The label: a dark strip with white text across the top of the last row.
    let strip = &rows[2][..w * 18 * 3];
    let white = strip
        .chunks(3)
        .filter(|p| p.iter().all(|v| *v > 200))
        .count();
    let dark = strip
        .chunks(3)
        .filter(|p| p.iter().all(|v| *v < 64))
        .count();
    assert!(
        white > 50 && dark > strip.len() / 3 / 2,
        "white {white}, dark {dark}"
    );
    // Below it, the scene rendered after the fall, not the reset of seed 0.
    let below = |r: &[u8]| r[w * 20 * 3..].to_vec();
    let differ = below(rows[2])
        .iter()
        .zip(below(rows[0]))
        .filter(|(a, b)| a.abs_diff(*b) > 30)
        .count();
    assert!(differ > 300, "{differ} bytes differ from seed 0's row");
    // A goal that holds where it is set but not for the rule's 10 steps: the cup held in the
    // air by nothing.
    let (path, _) = crafted(
        "airborne",
        &[
            ("min = -0.005, max = 0.01", "min = 0.05, max = 0.1"),
            (
                "offset = [0.0, 0.0, 0.001] }]",
                "offset = [0.0, 0.0, 0.06] }]",
            ),
        ],
    );
    let report = check(&path);
    assert!(
        report
            .lines
            .iter()
            .any(|l| l.contains("every condition holds after the 1 goal configuration")),
        "{:#?}",
        report.lines
    );
    let hit = failure_with(&report, "does not hold at rest");
    assert!(
        hit.contains("condition 'cup_on_saucer' stops holding"),
        "{hit}"
    );
    // The starting file's own goal rests on the saucer: no row for it on the sheet.
    let (path, _) = crafted("resting", &[]);
    let sheet = path.with_extension("sheet.png");
    let report = check_with_sheet(&path, Some(sheet.clone()));
    assert!(
        report.failures.is_empty() && report.lines.iter().any(|l| l.contains("holds at rest")),
        "{:#?}",
        report.lines
    );
    let line = sheet_line(&report);
    assert!(line.contains("(rows: seeds 0..2; columns"), "{line}");
    assert_eq!(read_png(&sheet).1, 2 * 160);
}

/// The check's failure that contains `needle`; the report's lines in the panic otherwise.
fn failure_with<'a>(
    report: &'a dexforge_envs::taskfile::check::CheckReport,
    needle: &str,
) -> &'a String {
    report
        .failures
        .iter()
        .find(|f| f.contains(needle))
        .unwrap_or_else(|| panic!("no failure with '{needle}': {:#?}", report.lines))
}

/// The check's line naming its contact sheet; the report's lines in the panic otherwise.
fn sheet_line(report: &dexforge_envs::taskfile::check::CheckReport) -> &String {
    report
        .lines
        .iter()
        .find(|l| l.starts_with("sheet "))
        .unwrap_or_else(|| panic!("no sheet line: {:#?}", report.lines))
}
