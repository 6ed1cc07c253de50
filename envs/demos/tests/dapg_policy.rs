//! The DAPG expert policies: read from their original pickles without running anything, their
//! mean actions equal the reference stack's, and the restricted reader refuses pickles that
//! would run code or expand past its budget.

use dexforge_datasets::pickle::{self, Allow, Value};
use dexforge_demos::dapg_policy::{DapgPolicy, SHIPPED};

#[test]
fn the_shipped_policies_have_the_published_layer_sizes() {
    for (task, obs, act) in [
        ("door", 39, 28),
        ("hammer", 46, 26),
        ("pen", 45, 24),
        ("relocate", 39, 30),
    ] {
        let p = DapgPolicy::shipped(task).unwrap();
        assert_eq!((p.obs_dim(), p.action_dim()), (obs, act), "{task}");
    }
    let e = DapgPolicy::shipped("pan").unwrap_err().to_string();
    assert!(
        e.contains("no DAPG policy") && e.contains("door, hammer, pen, relocate"),
        "{e}"
    );
}

/// The fixture: observations of rollouts in gymnasium-robotics and the mean actions PyTorch
/// computes for them from the same pickles (scripts/gen_dapg_policy_fixtures.py).
#[test]
fn mean_actions_equal_the_reference_stack() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/dapg_policy_actions.json"
    ))
    .unwrap();
    let fixture: serde_json::Value = serde_json::from_str(&text).unwrap();
    let tasks = fixture["tasks"].as_object().unwrap();
    assert_eq!(tasks.len(), SHIPPED.len());
    for (task, case) in tasks {
        let policy = DapgPolicy::shipped(task).unwrap();
        let rows = |k: &str| -> Vec<Vec<f64>> { serde_json::from_value(case[k].clone()).unwrap() };
        let (obs, actions) = (rows("obs"), rows("action"));
        assert!(obs.len() >= 40, "{task}");
        let mut worst = 0.0f64;
        for (o, want) in obs.iter().zip(&actions) {
            let got = policy.mean_action(o).unwrap();
            assert_eq!(got.len(), want.len());
            for (g, w) in got.iter().zip(want) {
                // float32 throughout, as mjrl; the sums' order differs from torch's kernels.
                worst = worst.max((g - w).abs() / w.abs().max(1.0));
            }
        }
        assert!(worst < 2e-5, "{task}: worst relative difference {worst:e}");
    }
}

#[test]
fn a_policy_pickle_that_would_run_code_is_refused_by_name() {
    // The door policy with its first class swapped for os.system: the same length, so every
    // offset after it holds; refused at the global, before anything is built.
    let door = SHIPPED[0].1;
    let class = b"mjrl.policies.gaussian_mlp\nMLP\n";
    let at = door.windows(class.len()).position(|w| w == class).unwrap();
    let mut evil = door.to_vec();
    // Pad inside the module name so the line structure (module\nname\n) stays.
    let swap = [
        b"os".as_slice(),
        &vec![b' '; class.len() - b"os\nsystem\n".len()],
        b"\nsystem\n",
    ]
    .concat();
    evil[at..at + class.len()].copy_from_slice(&swap);
    let e = DapgPolicy::from_bytes(&evil, "evil.pickle")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("evil.pickle: byte 2: global 'os"), "{e}");
    assert!(e.contains("system' is refused"), "{e}");

    // getattr is admitted only on torch's function table, so it cannot reach a callable.
    let e = pickle::read_with(
        b"c__builtin__\ngetattr\n(cposix\nsystem\nS'x'\ntR.",
        Allow::TorchModules,
        pickle::DEFAULT_BUDGET,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("global 'posix.system' is refused"),
        "{e}"
    );
    let e = pickle::read_with(
        b"c__builtin__\ngetattr\n(c__builtin__\ngetattr\nU\x01xtR.",
        Allow::TorchModules,
        pickle::DEFAULT_BUDGET,
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("only on torch._C._VariableFunctions"),
        "{e}"
    );
    // The module profile is opt-in: the plain reader refuses even the admitted classes.
    let e = pickle::read(door).unwrap_err();
    assert!(
        e.to_string()
            .contains("'mjrl.policies.gaussian_mlp.MLP' is refused"),
        "{e}"
    );
    // An admitted class given constructor arguments is refused too.
    let e = pickle::read_with(
        b"\x80\x02ctorch.nn.modules.linear\nLinear\nK\x01\x85\x81.",
        Allow::TorchModules,
        pickle::DEFAULT_BUDGET,
    )
    .unwrap_err();
    assert!(e.to_string().contains("with arguments is refused"), "{e}");
}

/// Ten references to the list before, eight levels deep: 10^8 lists from 50 bytes.
fn memo_bomb() -> Vec<u8> {
    let mut p = vec![0x80, 2, b']', b'q', 0];
    for level in 0..8u8 {
        p.push(b'(');
        for _ in 0..10 {
            p.extend([b'h', level]);
        }
        p.extend([b'l', b'q', level + 1]);
    }
    p.push(b'.');
    p
}

#[test]
fn memo_shared_lists_past_the_budget_are_refused() {
    let bomb = memo_bomb();
    for allow in [Allow::Data, Allow::TorchModules] {
        let e = pickle::read_with(&bomb, allow, pickle::DEFAULT_BUDGET).unwrap_err();
        assert!(e.to_string().contains("budget of 512 MiB"), "{e}");
    }
    assert!(pickle::read(&bomb).is_err());
    // Three levels (1,111 lists) fit the default budget but not one of 16 KiB.
    let mut small = bomb[..5 + 3 * 24].to_vec();
    small.push(b'.');
    let Value::List(top) = pickle::read(&small).unwrap() else {
        panic!("not a list")
    };
    assert_eq!(top.len(), 10);
    let e = pickle::read_with(&small, Allow::Data, 16 << 10).unwrap_err();
    assert!(e.to_string().contains("budget"), "{e}");
}
