//! The pose library file: saved expressions of one face round-trip bit for bit, bad
//! files get typed errors, a library of another face is refused or remapped by
//! handle name.

use std::sync::OnceLock;

use fatpad_core::rig::{bake, BakeParams, Pose, Rig};
use fatpad_core::DVec3;
use fatpad_gltf::{LibraryError, NamedPose, PoseFileError, PoseLibrary, RigIdentity, RigMatch};

fn rig() -> &'static Rig {
    static RIG: OnceLock<Rig> = OnceLock::new();
    RIG.get_or_init(|| {
        let (mesh, pads) = fatpad_core::rig::dome_fixture(21);
        bake(&mesh, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect("the dome bakes")
    })
}

fn pose(entries: &[(&str, [f64; 3])]) -> Pose {
    Pose { offsets: entries.iter().map(|(n, d)| (n.to_string(), DVec3::from_array(*d))).collect() }
}

fn library() -> PoseLibrary {
    let mut lib = PoseLibrary::new(rig());
    lib.poses
        .push(NamedPose { name: "smile".into(), pose: pose(&[("u.L.a", [0.1 + 0.2, 1.0 / 3.0, -7e-3])]) });
    lib.poses.push(NamedPose {
        name: "jaw open".into(),
        pose: pose(&[("l.L.a", [0.0, -0.0049999999999999975, 0.0]), ("l.R.a", [0.0, -0.005, 1e-17])]),
    });
    lib.poses.push(NamedPose { name: "rest".into(), pose: Pose::default() });
    lib
}

#[test]
fn a_library_round_trips_bit_for_bit() {
    let lib = library();
    let text = lib.to_json();
    let back = PoseLibrary::from_json(&text).expect("reads back");
    assert_eq!(back, lib);
    for (a, b) in back.poses.iter().zip(&lib.poses) {
        for (name, d) in &b.pose.offsets {
            assert_eq!(a.pose.offsets[name].to_array().map(f64::to_bits), d.to_array().map(f64::to_bits));
        }
    }
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    assert_eq!(v["fatpadLibrary"], 1);
    assert_eq!(v["rig"]["weldedVertices"], rig().rest.len());
    assert_eq!(v["rig"]["handles"].as_array().map(Vec::len), Some(rig().handles.len()));
    assert_eq!(v["poses"][1]["name"], "jaw open");
    assert_eq!(v["poses"][0]["handles"]["u.L.a"][0], 0.1 + 0.2);
    assert_eq!(back.for_rig(rig()).expect("same face").1, RigMatch::Same);
}

#[test]
fn bad_libraries_get_typed_errors() {
    let good: serde_json::Value = serde_json::from_str(&library().to_json()).expect("json");
    let with = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        edit(&mut v);
        PoseLibrary::from_json(&v.to_string())
    };
    assert!(matches!(PoseLibrary::from_json("{\"fatpadLibrary\": 1,"), Err(LibraryError::Json(_))));
    let single = PoseLibrary::from_json("{\"handles\": {}}");
    assert!(
        matches!(&single, Err(LibraryError::NotALibrary(m)) if m.contains("single pose file")),
        "{single:?}"
    );
    assert!(matches!(
        with(&|v| v["fatpadLibrary"] = 2.into()),
        Err(LibraryError::Version { found: 2, expected: 1 })
    ));
    assert!(
        matches!(with(&|v| v["poses"][1]["name"] = "smile".into()), Err(LibraryError::DuplicateName(n)) if n == "smile")
    );
    assert!(
        matches!(with(&|v| v["poses"][1]["name"] = " ".into()), Err(LibraryError::Field { path, .. }) if path == "poses[1].name")
    );
    assert!(matches!(
        with(&|v| v["poses"][0]["handles"]["u.L.a"] = serde_json::json!([1, null, 0])),
        Err(LibraryError::Pose { index: 0, source: PoseFileError::NotFinite(_), .. })
    ));
    assert!(matches!(
        with(&|v| v["poses"][0]["handles"]["nose"] = serde_json::json!([0, 0.001, 0])),
        Err(LibraryError::UnknownHandle { handle, .. }) if handle == "nose"
    ));
    assert!(
        matches!(with(&|v| v["rig"]["fingerprint"] = 3.into()), Err(LibraryError::Field { path, .. }) if path == "rig.fingerprint")
    );
}

#[test]
fn another_face_is_refused_or_remapped_by_handle_name() {
    let lib = library();
    // The same handles on another face (another topology or a remeshed head).
    let mut other = lib.clone();
    other.rig.welded_vertices = 5000;
    other.rig.fingerprint = "fnv1a64:0000000000000000".into();
    other.rig.handles.reverse();
    let (remapped, how) = other.for_rig(rig()).expect("remapped");
    assert_eq!(how, RigMatch::ByHandleName);
    assert_eq!(remapped.rig, RigIdentity::of(rig()));
    assert_eq!(remapped.poses, lib.poses);
    // Other handles: refused, naming them.
    let mut stranger = lib.clone();
    stranger.rig.handles = vec!["brow.L".into(), "brow.R".into()];
    stranger.rig.welded_vertices = 3311;
    stranger.poses.clear();
    let err = stranger.for_rig(rig()).expect_err("another face");
    let msg = err.to_string();
    assert!(matches!(err, LibraryError::OtherFace { theirs_vertices: 3311, .. }));
    assert!(msg.contains("another face") && msg.contains("\"brow.L\""), "{msg}");
}
