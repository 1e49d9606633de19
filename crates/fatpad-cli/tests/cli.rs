//! End-to-end tests of the `fatpad` command on real files written by the test.
//! They check what a user of the command sees: its output format, its exit codes
//! and its one-line error messages.

use std::path::Path;
use std::process::Output;

mod common;
use common::*;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write fixture");
    p.display().to_string()
}

/// An n×n flat grid of spacing h in the z = 0 plane, as OBJ text.
fn grid_obj(n: usize, h: f64, z: f64) -> String {
    let mut s = String::from("# flat grid\n");
    for j in 0..n {
        for i in 0..n {
            s += &format!("v {} {} {}\n", i as f64 * h, j as f64 * h, z);
        }
    }
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = j * n + i + 1;
            s += &format!("f {} {} {} {}\n", a, a + 1, a + n + 1, a + n);
        }
    }
    s
}

fn assert_bad_input(o: &Output) {
    assert_eq!(o.status.code(), Some(2), "stderr: {}", stderr(o));
    let err = stderr(o);
    assert_eq!(err.trim_end().lines().count(), 1, "one-line message expected, got: {err}");
    assert!(!err.contains("panicked") && !err.contains("backtrace"), "{err}");
}

#[test]
fn geodesic_on_a_flat_grid_is_euclidean_in_file_order() {
    let dir = scratch("geo");
    let n = 9;
    let mesh = write(&dir, "grid.obj", &grid_obj(n, 0.125, 0.0));
    let o = fatpad(&["geodesic", &mesh, "--source", "40"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let d: Vec<f64> = stdout(&o).lines().map(|l| l.parse().expect("a number per line")).collect();
    assert_eq!(d.len(), n * n);
    for (k, dk) in d.iter().enumerate() {
        let (i, j) = ((k % n) as f64, (k / n) as f64);
        let exact = 0.125 * ((i - 4.0).powi(2) + (j - 4.0).powi(2)).sqrt();
        // Flat meshes need no oracle: exact MMP is exact up to rounding.
        assert!((dk - exact).abs() < 1e-9, "vertex {k}: {dk} vs {exact}");
    }
}

#[test]
fn geodesic_bound_prints_inf_and_several_sources_take_the_minimum() {
    let dir = scratch("geobound");
    let mesh = write(&dir, "grid.obj", &grid_obj(9, 0.125, 0.0));
    let o = fatpad(&["geodesic", &mesh, "--source", "0", "--source", "80", "--max-distance", "0.3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<String> = stdout(&o).lines().map(String::from).collect();
    assert_eq!(lines[0], "0");
    assert_eq!(lines[80], "0");
    assert_eq!(lines[40], "inf", "the centre is 0.707 from both corners");
    assert!((lines[1].parse::<f64>().expect("number") - 0.125).abs() < 1e-12);
    assert!((lines[79].parse::<f64>().expect("number") - 0.125).abs() < 1e-12);
}

#[test]
fn geodesic_seam_duplicates_share_their_distance() {
    let dir = scratch("seam");
    // Two triangles of a unit square; vertex 1 and 3 of the file are the same point.
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nf 4 5 3\n";
    let mesh = write(&dir, "seam.obj", obj);
    let o = fatpad(&["geodesic", &mesh, "--source", "0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let d: Vec<f64> = stdout(&o).lines().map(|l| l.parse().expect("number")).collect();
    assert_eq!(d.len(), 5, "one line per file vertex");
    assert_eq!(d[1], d[3]);
    assert!((d[4] - 2f64.sqrt()).abs() < 1e-12);
}

#[test]
fn green_matches_the_cube_test_vector() {
    let dir = scratch("green");
    let cage = write(&dir, "cube.obj", CUBE_OBJ);
    let points = write(&dir, "points.txt", "# one point\n0.3 0.2 0.7\n\n0.5 0.5 0.5\n");
    let o = fatpad(&["green", &cage, &points]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: Vec<Vec<f64>> =
        stdout(&o).lines().map(|l| l.split(' ').map(|x| x.parse().expect("number")).collect()).collect();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0].len(), 8 + 12, "φ of 8 vertices then ψ of 12 faces");
    // docs/design.md's vector; 1e-12 leaves room for a different but exact summation order.
    let expect = [
        (0, 0.20686562876883288),
        (4, 0.2894817554903007),
        (8, 0.04726614145540621),
        (13, 0.11750961746572536),
    ];
    for (k, v) in expect {
        assert!((rows[0][k] - v).abs() < 1e-12, "column {k}: {} vs {v}", rows[0][k]);
    }
    // The cube's centre projects onto edge lines: finite, and Σφ = 1.
    let sum: f64 = rows[1][..8].iter().sum();
    assert!((sum - 1.0).abs() < 1e-12, "Σφ = {sum}");
}

#[test]
fn hausdorff_of_a_plane_shifted_by_d_is_d() {
    let dir = scratch("haus");
    let a = write(&dir, "a.obj", &grid_obj(6, 0.2, 0.0));
    let b = write(&dir, "b.obj", &grid_obj(6, 0.2, 0.0125));
    let o = fatpad(&["hausdorff", &a, &b, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(stdout(&o).trim()).expect("one JSON object");
    for key in ["rms", "max"] {
        let x = v[key].as_f64().expect("number");
        assert!((x - 0.0125).abs() < 1e-12, "{key} = {x}");
    }
    let text = fatpad(&["hausdorff", &a, &b]);
    assert!(stdout(&text).contains("symmetric rms 0.0125"), "{}", stdout(&text));
}

#[test]
fn inspect_reports_welding_and_boundary_loops() {
    let dir = scratch("inspect");
    // A grid with one seam: the first row repeated as separate vertices.
    let mesh = write(&dir, "grid.obj", &grid_obj(5, 0.25, 0.0));
    let o = fatpad(&["inspect", &mesh, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(stdout(&o).trim()).expect("JSON");
    assert_eq!(v["file_vertices"], 25);
    assert_eq!(v["welded_vertices"], 25);
    assert_eq!(v["welded_triangles"], 32);
    assert_eq!(v["boundary_loops"], serde_json::json!([16]));
    let text = fatpad(&["inspect", &mesh]);
    assert!(stdout(&text).contains("boundary    1 loops"), "{}", stdout(&text));
}

#[test]
fn inspect_warns_about_degenerate_triangles() {
    let dir = scratch("degenerate");
    let mesh = write(&dir, "d.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n");
    let o = fatpad(&["inspect", &mesh, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(stdout(&o).trim()).expect("JSON");
    let w = v["warnings"].as_array().expect("list");
    assert!(w.iter().any(|w| w.as_str().is_some_and(|s| s.contains("degenerate"))), "{w:?}");
}

#[test]
fn bad_input_exits_2_with_one_line() {
    let dir = scratch("bad");
    let grid = write(&dir, "grid.obj", &grid_obj(4, 1.0, 0.0));
    let nan = write(&dir, "nan.obj", "v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n");
    let out_of_range = write(&dir, "oor.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n");
    let garbage = write(&dir, "garbage.glb", "glTF\u{2}\0\0\0this is not a glb");
    let points = write(&dir, "p.txt", "0 0 zero\n");
    let cube = write(&dir, "cube.obj", CUBE_OBJ);
    let open = write(&dir, "open.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\n");
    let missing = dir.join("missing.obj").display().to_string();
    for args in [
        vec!["geodesic", missing.as_str(), "--source", "0"],
        vec!["geodesic", grid.as_str(), "--source", "16"],
        vec!["geodesic", grid.as_str(), "--source", "0", "--max-distance", "-1"],
        vec!["geodesic", nan.as_str(), "--source", "0"],
        vec!["inspect", out_of_range.as_str()],
        vec!["inspect", garbage.as_str()],
        vec!["green", cube.as_str(), points.as_str()],
        vec!["green", open.as_str(), points.as_str()],
        vec!["hausdorff", grid.as_str(), missing.as_str()],
    ] {
        let o = fatpad(&args);
        assert_bad_input(&o);
        assert!(o.stdout.is_empty(), "{args:?} printed to stdout");
    }
    let o = fatpad(&["geodesic", nan.as_str(), "--source", "0"]);
    assert!(stderr(&o).contains("vertex 1"), "the message names the element: {}", stderr(&o));
}

#[test]
fn every_subcommand_has_help() {
    for sub in ["geodesic", "green", "hausdorff", "inspect"] {
        let o = fatpad(&[sub, "--help"]);
        assert!(o.status.success(), "{sub} --help");
        assert!(stdout(&o).contains("Usage"), "{sub}: {}", stdout(&o));
    }
    let o = fatpad(&["no-such-command"]);
    assert_bad_input(&o);
    let o = fatpad(&["geodesic", "mesh.obj", "--sauce", "1"]);
    assert_bad_input(&o);
}
