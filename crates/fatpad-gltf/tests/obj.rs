//! OBJ import: statement forms, triangulation, groups, and errors with line numbers.

use fatpad_core::DVec3;
use fatpad_gltf::{
    read_obj, read_obj_polygons, write_obj, ImportError, ImportWarning, MeshFormat, ObjCorner,
};

fn err(text: &str) -> ImportError {
    match read_obj(text) {
        Ok(_) => panic!("expected an error for {text:?}"),
        Err(e) => e,
    }
}

const GRID: &str = "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nv 1 1 0\nv 2 1 0\n";

#[test]
fn quads_and_pentagons_are_fan_triangulated() {
    let m = read_obj(&format!("{GRID}f 1 2 5 4\nf 2 3 6 5\n")).expect("valid");
    assert_eq!(m.format, MeshFormat::Obj);
    assert_eq!(m.file_triangles, vec![[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]]);
    let m = read_obj("v 0 0 0\nv 1 0 0\nv 1.5 1 0\nv 0.5 1.5 0\nv -0.5 1 0\nf 1 2 3 4 5\n").expect("valid");
    assert_eq!(m.file_triangles, vec![[0, 1, 2], [0, 2, 3], [0, 3, 4]]);
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
}

#[test]
fn v_order_is_the_vertex_order() {
    // Vertices listed in an order unrelated to face order, one unused.
    let text = "v 5 5 5\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 4 2 3\n";
    let m = read_obj(text).expect("valid");
    let v = |x, y, z| DVec3::new(x, y, z);
    assert_eq!(m.file_positions, vec![v(5., 5., 5.), v(0., 0., 1.), v(1., 0., 1.), v(0., 1., 1.)]);
    assert_eq!(m.welded.mesh.positions, m.file_positions);
    assert_eq!(m.welded.original_to_welded, vec![0, 1, 2, 3]);
    assert_eq!(m.file_triangles, vec![[3, 1, 2]]);
    assert_eq!(m.render.file_vertex, vec![0, 1, 2, 3]);
    assert!(m.warnings.iter().any(|w| matches!(
        w,
        ImportWarning::Mesh(fatpad_core::MeshWarning::UnreferencedVertex { vertex: 0 })
    )));
}

#[test]
fn identical_v_lines_are_welded() {
    let m = read_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nf 4 5 3\n").expect("valid");
    assert_eq!(m.welded.mesh.positions.len(), 4);
    assert_eq!(m.welded.original_to_welded, vec![0, 1, 2, 1, 3]);
}

#[test]
fn corner_forms_and_render_vertices() {
    let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n\
                vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n\
                vn 0 0 1\n\
                f 1/1/1 2/2/1 3/3/1\nf 1/5/1 3/3/1 4/4/1\n";
    let m = read_obj(text).expect("valid");
    assert_eq!(m.file_triangles, vec![[0, 1, 2], [0, 2, 3]]);
    // Vertex 1 (index 0) appears with two UVs: 5 render vertices.
    assert_eq!(m.render.file_vertex, vec![0, 1, 2, 0, 3]);
    assert_eq!(m.render.triangles, vec![[0, 1, 2], [3, 2, 4]]);
    assert_eq!(m.render.uvs.as_ref().expect("uvs")[3], [0.5, 0.5]);
    assert_eq!(m.render.normals, Some(vec![DVec3::Z; 5]));
    assert_eq!(m.render_positions()[3], DVec3::ZERO);

    let m = read_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n").expect("valid");
    assert_eq!(m.render.uvs, Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]));
    assert_eq!(m.render.normals, None);
    let m = read_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n").expect("valid");
    assert_eq!(m.render.uvs, None);
    assert_eq!(m.render.normals, Some(vec![DVec3::Z; 3]));
}

#[test]
fn negative_indices_are_relative() {
    let text =
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf -3/-3 -2/-2 -1/-1\nv 1 1 0\nf -3 -1 -2\n";
    let m = read_obj(text).expect("valid");
    assert_eq!(m.file_triangles, vec![[0, 1, 2], [1, 3, 2]]);
    let e = err("v 0 0 0\nv 1 0 0\nf -1 -2 -3\n");
    assert!(matches!(e, ImportError::ObjIndexOutOfRange { line: 3, kind: "v", index: -3, count: 2 }), "{e}");
}

#[test]
fn groups_keep_names_and_triangle_ranges() {
    let text = format!(
        "o head\n{GRID}f 1 2 3\ng skin face\nf 1 2 5 4\ng empty\ng eyes\nf 2 3 6\nf 4 5 6\ng skin face\nf 3 6 5\n"
    );
    let m = read_obj(&text).expect("valid");
    assert_eq!(m.name.as_deref(), Some("head"));
    let groups: Vec<_> = m.groups.iter().map(|g| (g.name.as_str(), g.triangles.clone())).collect();
    assert_eq!(groups, vec![("head", 0..1), ("skin face", 1..3), ("eyes", 3..5), ("skin face", 5..6)]);
}

#[test]
fn comments_blank_lines_crlf_continuation_and_ignored_statements() {
    let text =
        "# a comment\r\nmtllib head.mtl\r\n\r\nv 0 0 0 1.0\r\nv 1 0 0 0.2 0.3 0.4\r\nv 0 1 0 # inline\r\n\
                usemtl skin\r\ns 1\r\nl 1 2\r\np 1\r\nf 1 \\\r\n 2 3\r\ns off\r\n";
    let m = read_obj(text).expect("valid");
    assert_eq!(m.file_positions.len(), 3);
    assert_eq!(m.file_triangles, vec![[0, 1, 2]]);
}

#[test]
fn syntax_errors_name_the_line() {
    let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 x\n");
    assert_eq!(e.to_string(), "line 5: face v index \"x\" is not an integer");
    let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n");
    assert!(matches!(e, ImportError::ObjSyntax { line: 4, .. }), "{e}");
    let e = err("v 0 0\n");
    assert_eq!(e.to_string(), "line 1: `v` needs 3 numbers, found 2");
    let e = err("v 0 0 zero\n");
    assert!(matches!(e, ImportError::ObjSyntax { line: 1, .. }));
    let e = err("v 0 0 0\nv 1 0 0\nf 1 2\n");
    assert_eq!(e.to_string(), "line 3: a face needs at least 3 corners, found 2");
    let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/2/3/4 2 3\n");
    assert!(matches!(e, ImportError::ObjSyntax { line: 4, .. }));
    let e = err("cstype bspline\n");
    assert!(matches!(e, ImportError::ObjSyntax { line: 1, .. }));
    // Forward references are allowed, but they must exist at the end of the file.
    assert!(read_obj("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").is_ok());
    let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
    assert_eq!(e.to_string(), "line 4: v index 4 is out of range (3 v in the file)");
    let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n");
    assert!(matches!(e, ImportError::ObjIndexOutOfRange { line: 5, kind: "vt", index: 2, count: 1 }), "{e}");
}

#[test]
fn empty_and_non_finite() {
    assert!(matches!(err("v 0 0 0\n"), ImportError::EmptyMesh { vertices: 1 }));
    assert!(matches!(err(""), ImportError::EmptyMesh { vertices: 0 }));
    let e = err("v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
    assert!(matches!(e, ImportError::NonFinitePosition { vertex: 1, .. }), "{e}");
    // A triangle with a repeated vertex collapses: nothing left.
    assert!(matches!(err("v 0 0 0\nv 1 0 0\nf 1 1 2\n"), ImportError::EmptyMesh { .. }));
}

#[test]
fn partial_uvs_are_dropped_with_a_warning() {
    let m = read_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 2 4 3\n").expect("valid");
    assert_eq!(m.render.uvs, None);
    assert_eq!(m.render.file_vertex, vec![0, 1, 2, 3]);
    assert!(m.warnings.contains(&ImportWarning::DroppedAttribute {
        attribute: "vt",
        reason: "line 7 has a face corner without it".into()
    }));
}

#[test]
fn write_obj_round_trips_full_precision() {
    let positions = vec![
        DVec3::new(0.1, -1e-7, 1.0 / 3.0),
        DVec3::new(12_345.678_912_345, 2f64.sqrt(), -0.0),
        DVec3::new(5e-324, -1e5, std::f64::consts::PI),
    ];
    let text = write_obj(&positions, &[[0, 1, 2]]);
    assert!(text.contains("f 1 2 3\n"));
    // Beyond the supported range (±1e5) the text is written but refused on import.
    let far = write_obj(&[positions[0], positions[1], DVec3::new(0.0, 1e300, 0.0)], &[[0, 1, 2]]);
    assert!(far.contains(&format!("{}", 1e300)), "{far}");
    assert!(read_obj(&far).is_err());
    let m = read_obj(&text).expect("valid");
    assert_eq!(
        m.file_positions.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>(),
        positions.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>()
    );
    assert_eq!(m.file_triangles, vec![[0, 1, 2]]);
}

#[test]
fn load_mesh_reads_obj_files() {
    let dir = std::env::temp_dir().join(format!("fatpad-gltf-obj-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("tri.OBJ");
    std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").expect("write");
    let m = fatpad_gltf::load_mesh(&path).expect("valid");
    assert_eq!(m.file_triangles.len(), 1);
    let other = dir.join("tri.txt");
    std::fs::write(&other, "v 0 0 0\n").expect("write");
    assert!(matches!(fatpad_gltf::load_mesh(&other), Err(ImportError::UnknownFormat { .. })));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn polygons_keep_the_files_corners_groups_and_forward_references() {
    // A quad and a triangle in two groups; the triangle's `vt` refers forward, its `vn` back.
    let text = "o head\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\ng skin\nf 1/1 2/1 3/1 4/1\n\
                g lips\nf 1/2/-1 3/2/1 4/2/1\nvt 1 1\n";
    let obj = read_obj_polygons(text).expect("valid");
    assert_eq!((obj.positions.len(), obj.uvs.len(), obj.normals.len()), (4, 2, 1));
    assert_eq!(obj.name.as_deref(), Some("head"));
    assert_eq!(obj.faces.len(), 2);
    let [quad, tri] = [&obj.faces[0], &obj.faces[1]];
    assert_eq!((quad.line, tri.line), (9, 11));
    assert_eq!(obj.face_corners(quad).len(), 4);
    assert_eq!(
        obj.face_corners(tri),
        &[
            ObjCorner { v: 0, vt: Some(1), vn: Some(0) },
            ObjCorner { v: 2, vt: Some(1), vn: Some(0) },
            ObjCorner { v: 3, vt: Some(1), vn: Some(0) },
        ]
    );
    assert_eq!((obj.group_name(quad), obj.group_name(tri)), (Some("skin"), Some("lips")));
    // read_obj triangulates the same corners: the quad fans into two triangles.
    let mesh = read_obj(text).expect("valid");
    assert_eq!(mesh.file_triangles, vec![[0, 1, 2], [0, 2, 3], [0, 2, 3]]);
    assert_eq!(
        mesh.groups.iter().map(|g| (g.name.as_str(), g.triangles.clone())).collect::<Vec<_>>(),
        vec![("skin", 0..2), ("lips", 2..3)],
        "the `o` statement's group has no triangle"
    );
    // An index past the end is refused with its line, once the whole file is read.
    assert!(matches!(
        read_obj_polygons("v 0 0 0\nv 1 0 0\nf 1 2 3\n"),
        Err(ImportError::ObjIndexOutOfRange { line: 3, kind: "v", index: 3, count: 2 })
    ));
}
