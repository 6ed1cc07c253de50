//! Parse -> write -> compile reproduces the reference Adroit scenes exactly.

use dexforge_mjcf::Mjcf;
use dexforge_mjcf::mujoco_rs::prelude::MjModel;
use dexforge_tests::{model_differences, scratch};

const EXPECTED: [(&str, i64, i64, i64); 4] = [
    ("door", 30, 30, 28),
    ("hammer", 33, 33, 26),
    ("pen", 30, 30, 24),
    ("relocate", 36, 36, 30),
];

#[test]
fn adroit_scenes_round_trip_through_the_typed_model() {
    let out = scratch("roundtrip");
    for (task, nq, nv, nu) in EXPECTED {
        let path = dexforge_envs::reference::scene_path(task).unwrap();
        let reference = MjModel::from_xml(&path).unwrap();
        let f = reference.ffi();
        assert_eq!((f.nq, f.nv, f.nu), (nq, nv, nu), "{task}: reference sizes");

        let parsed = Mjcf::from_file(&path).unwrap();
        // In memory: write, load through MuJoCo's virtual file system.
        let compiled = parsed.compile().unwrap();
        let diff = model_differences(&reference, &compiled, 1e-12);
        assert!(diff.is_empty(), "{task} (in memory): {diff:#?}");

        // On disk, from another folder: asset paths must be rewritten to resolve from there.
        let saved = out.join(format!("{task}.xml"));
        parsed.save(&saved).unwrap();
        let reloaded = MjModel::from_xml(&saved).unwrap();
        let diff = model_differences(&reference, &reloaded, 1e-12);
        assert!(diff.is_empty(), "{task} (saved): {diff:#?}");

        // Writing is deterministic, and parsing what was written gives the same tree.
        let again = Mjcf::from_file(&saved).unwrap();
        assert_eq!(again.to_xml(), std::fs::read_to_string(&saved).unwrap());
    }
}

#[test]
fn every_element_remembers_its_file_and_line() {
    let path = dexforge_envs::reference::scene_path("door").unwrap();
    let m = Mjcf::from_file(&path).unwrap();
    let handle = m.find(dexforge_mjcf::Kind::Site, "S_handle").unwrap();
    let o = handle.origin().unwrap();
    assert!(o.file.ends_with("adroit_door.xml"));
    let text = std::fs::read_to_string(&path).unwrap();
    let line = text.lines().nth(o.line as usize - 1).unwrap();
    assert!(line.contains("name=\"S_handle\""), "{line}");
    // Elements spliced from an include name the included file.
    let palm = m.find(dexforge_mjcf::Kind::Geom, "C_palm0").unwrap();
    assert!(palm.origin().unwrap().file.ends_with("adroit_model.xml"));
}

#[test]
fn an_include_beside_an_attached_model_keeps_every_file_s_directory() {
    use dexforge_mjcf::{Body, Geom, Include, Kind};
    // The scene's included file names a mesh beside the scene; the attached part's mesh sits
    // beside the part's own file, in another folder.
    let (scene_dir, part_dir) = (scratch("include_scene"), scratch("include_part"));
    let stl = dexforge_assets::mesh::Mesh::cuboid([0.02; 3]).to_stl();
    std::fs::write(scene_dir.join("inc.stl"), &stl).unwrap();
    std::fs::write(
        scene_dir.join("inc.xml"),
        "<mujocoinclude>\n  <mesh name=\"inc\" file=\"inc.stl\"/>\n</mujocoinclude>\n",
    )
    .unwrap();
    std::fs::write(part_dir.join("part.stl"), &stl).unwrap();
    let part = Mjcf::from_xml(
        "<mujoco model=\"part\">\n  <asset>\n    <mesh name=\"part\" file=\"part.stl\"/>\n  </asset>\n  <worldbody>\n    <body name=\"p\">\n      <geom type=\"mesh\" mesh=\"part\"/>\n    </body>\n  </worldbody>\n</mujoco>\n",
        part_dir.join("part.xml"),
    )
    .unwrap();
    let mut scene = Mjcf::new("scene");
    scene.set_dir(&scene_dir);
    scene.asset().add(Include::file("inc.xml"));
    scene.worldbody().add(Body::new("b").add(Geom::mesh("inc")));
    scene.attach(&part, "part/", None).unwrap();
    let model = scene.compile().unwrap();
    assert_eq!(model.ffi().nmesh, 2);
    // Elements written in code keep their origin (none) through the flattening.
    let flat = scene.flattened().unwrap();
    assert!(flat.find(Kind::Body, "b").unwrap().origin().is_none());
    let inc = flat.find(Kind::Mesh, "inc").unwrap();
    assert!(inc.origin().unwrap().file.ends_with("inc.xml"));
}
