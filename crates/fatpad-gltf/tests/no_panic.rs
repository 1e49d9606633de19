//! No input makes a reader panic: truncated prefixes and seeded random byte flips
//! of valid files must give `Ok` or `Err`. Inputs a run ever found to panic are kept
//! below as regression tests.

mod common;

use std::panic::{catch_unwind, AssertUnwindSafe};

use fatpad_core::rng::SplitMix64;
use fatpad_gltf::{
    no_external, read_gltf, read_obj, write_glb, write_gltf_embedded, GltfAsset, MeshSelector,
};

/// Whether the reader returned `Ok`; fails the test if it panicked.
fn gltf_survives(bytes: &[u8], what: &str) -> bool {
    let r = catch_unwind(AssertUnwindSafe(|| {
        let ok = read_gltf(bytes, &no_external, MeshSelector::First).is_ok();
        // The rig reader will read arbitrary accessors: those must not panic either.
        if let Ok(asset) = GltfAsset::parse(bytes, &no_external) {
            for i in 0..asset.root().accessors.len().min(8) {
                let _ = asset.read_accessor(i);
            }
        }
        ok
    }));
    r.unwrap_or_else(|_| panic!("glTF reader panicked on {what}"))
}

fn obj_survives(text: &str, what: &str) {
    let r = catch_unwind(AssertUnwindSafe(|| {
        let _ = read_obj(text);
    }));
    assert!(r.is_ok(), "OBJ reader panicked on {what}: {text:?}");
}

/// Flips 1–4 random bytes (random values, or a random bit) of `valid`.
fn mutate(valid: &[u8], rng: &mut SplitMix64) -> Vec<u8> {
    let mut bytes = valid.to_vec();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(bytes.len() as u64) as usize;
        if rng.below(2) == 0 {
            bytes[at] ^= 1 << rng.below(8);
        } else {
            bytes[at] = rng.below(256) as u8;
        }
    }
    bytes
}

fn fixture_glb() -> Vec<u8> {
    let mut cube = common::split_cube();
    cube.extras = Some(serde_json::json!({"fatpad": {"version": 1}}));
    write_glb(&cube).expect("glb")
}

#[test]
fn truncated_glb_and_gltf_never_panic() {
    let glb = fixture_glb();
    for n in 0..glb.len() {
        gltf_survives(&glb[..n], &format!("glb prefix of {n} bytes"));
    }
    let gltf = write_gltf_embedded(&common::split_cube()).expect("gltf").into_bytes();
    for n in 0..gltf.len() {
        gltf_survives(&gltf[..n], &format!("gltf prefix of {n} bytes"));
    }
}

#[test]
fn bit_flipped_glb_and_gltf_never_panic() {
    let glb = fixture_glb();
    let gltf = write_gltf_embedded(&common::split_cube()).expect("gltf").into_bytes();
    let mut rng = SplitMix64::new(0x5EED_F00D);
    let mut ok = 0;
    for round in 0..3000 {
        ok += gltf_survives(&mutate(&glb, &mut rng), &format!("glb mutation round {round}")) as usize;
        ok += gltf_survives(&mutate(&gltf, &mut rng), &format!("gltf mutation round {round}")) as usize;
    }
    // Many mutations land in vertex data and still read: the deep paths are reached.
    assert!((500..5500).contains(&ok), "{ok} of 6000 mutated files read");
}

/// Digit edits in the JSON reach the accessor and index code (counts, offsets,
/// strides, component types) far more often than random bytes do.
#[test]
fn edited_json_numbers_never_panic() {
    let gltf = write_gltf_embedded(&common::split_cube()).expect("gltf").into_bytes();
    let digits: Vec<usize> = (0..gltf.len()).filter(|&i| gltf[i].is_ascii_digit()).take(2000).collect();
    let mut rng = SplitMix64::new(42);
    let mut ok = 0;
    for round in 0..3000 {
        let mut bytes = gltf.clone();
        let at = digits[rng.below(digits.len() as u64) as usize];
        bytes[at] = b"0123456789"[rng.below(10) as usize];
        if rng.below(4) == 0 {
            bytes.insert(at, b'9');
        }
        ok += gltf_survives(&bytes, &format!("json digit edit round {round}")) as usize;
    }
    assert!((100..2900).contains(&ok), "{ok} of 3000 edited files read");
}

#[test]
fn truncated_and_flipped_obj_never_panic() {
    let obj = "# head\no head\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n\
               g skin\nf 1/1/1 2/2/1 3/3/1 \\\n 4/4/1\ng lips\nf -4//-1 -2//-1 -1//-1\nusemtl a\ns 1\nl 1 2\n";
    for n in 0..=obj.len() {
        obj_survives(&obj[..n], &format!("prefix of {n} bytes"));
    }
    let mut rng = SplitMix64::new(7);
    for round in 0..5000 {
        let bytes = mutate(obj.as_bytes(), &mut rng);
        obj_survives(&String::from_utf8_lossy(&bytes), &format!("mutation round {round}"));
    }
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = SplitMix64::new(99);
    for round in 0..500 {
        let len = rng.below(200) as usize;
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.below(256) as u8).collect();
        if round % 2 == 0 && bytes.len() >= 12 {
            bytes[..4].copy_from_slice(b"glTF");
            bytes[4..8].copy_from_slice(&2u32.to_le_bytes());
        }
        gltf_survives(&bytes, &format!("random round {round}"));
        obj_survives(&String::from_utf8_lossy(&bytes), &format!("random round {round}"));
    }
}

/// Regressions: hand-made hostile headers and counts.
#[test]
fn hostile_inputs() {
    // Header length below the header size (the gltf crate underflows here).
    let mut glb = b"glTF".to_vec();
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&4u32.to_le_bytes());
    gltf_survives(&glb, "header length 4");
    // Chunk length u32::MAX.
    let mut glb2 = fixture_glb();
    glb2[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    gltf_survives(&glb2, "json chunk length u32::MAX");
    // Accessor count 0, huge count without buffer view, huge stride and offset.
    for accessor in [
        r#"{"bufferView":0,"componentType":5126,"count":0,"type":"VEC3"}"#,
        r#"{"componentType":5126,"count":18446744073709551615,"type":"VEC3"}"#,
        r#"{"componentType":5126,"count":4000000000,"type":"VEC3"}"#,
        r#"{"bufferView":0,"byteOffset":18446744073709551615,"componentType":5126,"count":3,"type":"VEC3"}"#,
        r#"{"bufferView":0,"componentType":5126,"count":3,"type":"MAT4","sparse":{"count":4294967295,"indices":{"bufferView":0,"componentType":5125},"values":{"bufferView":0}}}"#,
    ] {
        let doc = format!(
            r#"{{"asset":{{"version":"2.0"}},"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
            "accessors":[{accessor}],"bufferViews":[{{"buffer":0,"byteLength":36,"byteStride":252}}],
            "buffers":[{{"byteLength":36,"uri":"{}"}}]}}"#,
            fatpad_gltf::encode_data_uri(&[0u8; 36])
        );
        gltf_survives(doc.as_bytes(), accessor);
        assert!(read_gltf(doc.as_bytes(), &no_external, MeshSelector::First).is_err(), "{accessor}");
    }
}
