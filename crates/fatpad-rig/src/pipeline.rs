//! The rig pipeline: the template side ([`TemplateRig`]), registration, transfer, bake
//! and map back ([`rig_head`]), the report ([`report_json`]) and the rig file
//! ([`rig_glb`]).
//!
//! The bake's distances (cage offsets, normal radius) are metres in the template's
//! axes (+Y up, +Z front), so the head is baked in the template's frame (the
//! registration's similarity applied to the head's vertices) and the rig is mapped
//! back ([`fatpad_core::transfer::map_rig`]): rest positions are the file's own, bit for
//! bit; cages, Green coordinates and units are moved by the similarity.

use std::ops::ControlFlow;

use fatpad_core::register::{register_with, vertices_near_boundary, Landmark, RegisterError, RegisterParams};
use fatpad_core::rig::{bake_with, BakeParams, PadSpec, Rig};
use fatpad_core::transfer::{
    map_rig, transfer_with, Similarity, TemplateFace, Transfer, TransferError, TransferParams,
};
use fatpad_core::{DVec3, TriMesh};
use fatpad_gltf::rig::RiggedFace;
use fatpad_gltf::{ImportedMesh, MeshEdit, TargetEdit, Written};
use serde_json::{json, Value};

use crate::face::{load_face_bytes, pad_specs, FaceInput, Head};
use crate::frame::FileFrame;
use crate::template::Template;
use crate::{Flow, Progress, RigError, RigStage};

/// A pad with fewer vertices than this is reported as tiny (the template's own minimum).
pub const TINY_PAD: usize = 12;

/// The template side: the default face's welded mesh, pads, units and landmarks.
pub struct TemplateRig {
    /// The default face.
    pub face: FaceInput,
    /// Pads on its welded vertices.
    pub pads: Vec<PadSpec>,
    /// Units per welded vertex.
    pub units: Vec<(String, Vec<DVec3>)>,
    /// Its landmarks: (name, welded vertex).
    pub landmarks: Vec<(String, u32)>,
}

impl TemplateRig {
    /// The template from the default face's `.glb` bytes (`public/face.glb`, named
    /// `label` in messages), its fat pad template and its landmarks JSON
    /// (`public/templates/hm08/landmarks.json`).
    pub fn new(
        face_glb: &[u8],
        label: &str,
        template: &Template,
        landmarks_json: &str,
    ) -> Result<Self, RigError> {
        let face = load_face_bytes(face_glb, label)?;
        let pads = pad_specs(&face, template)?;
        let landmarks = template_landmarks(landmarks_json)?;
        let welded = &face.mesh.welded;
        let n = welded.mesh.positions.len();
        let mut first = vec![usize::MAX; n];
        for (r, &f) in face.mesh.render.file_vertex.iter().enumerate() {
            let w = welded.original_to_welded[f as usize] as usize;
            if first[w] == usize::MAX {
                first[w] = r;
            }
        }
        let units = face
            .targets
            .iter()
            .map(|(name, per_render)| {
                (
                    name.clone(),
                    first.iter().map(|&r| per_render.get(r).copied().unwrap_or(DVec3::ZERO)).collect(),
                )
            })
            .collect();
        Ok(Self { face, pads, units, landmarks })
    }

    /// The template's welded mesh.
    pub fn mesh(&self) -> &TriMesh {
        &self.face.mesh.welded.mesh
    }

    /// The template's landmarks' names, in order.
    pub fn landmark_names(&self) -> impl Iterator<Item = &str> {
        self.landmarks.iter().map(|(n, _)| n.as_str())
    }
}

/// The template fitted onto the head.
pub struct Fit {
    /// Template welded vertices on the head, the head's frame.
    pub deformed: Vec<DVec3>,
    /// The head's frame → the template's frame.
    pub to_template: Similarity,
    /// Residual of the fit, metres.
    pub residual_rms_m: f64,
    /// Largest residual, metres.
    pub residual_max_m: f64,
    /// Landmarks, the head's frame.
    pub landmarks: Vec<(String, DVec3)>,
}

/// A template's landmarks JSON (`{"landmarks": [{"name": …, "vertex": v}]}`,
/// docs/landmarks.md) as (name, welded vertex of the default face).
pub fn template_landmarks(json_text: &str) -> Result<Vec<(String, u32)>, RigError> {
    let bad = |what: &str| RigError::Landmarks(format!("template landmarks.json: {what}"));
    let doc: Value = serde_json::from_str(json_text).map_err(|e| bad(&e.to_string()))?;
    doc["landmarks"]
        .as_array()
        .ok_or_else(|| bad("no landmarks"))?
        .iter()
        .map(|l| {
            let name = l["name"].as_str().ok_or_else(|| bad("landmark without a name"))?;
            let v = l["vertex"]
                .as_u64()
                .and_then(|v| u32::try_from(v).ok())
                .ok_or_else(|| bad("landmark without a vertex"))?;
            Ok((name.to_string(), v))
        })
        .collect()
}

/// Why a landmarks document is unusable, before the file name is put in front.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LandmarksProblem {
    /// Not JSON.
    NotJson,
    /// Not `{"landmarks": [...]}`.
    Shape,
    /// One landmark is wrong (in words).
    Landmark(String),
}

/// Parses `{"landmarks": [{"name": …, "position": [x, y, z]}]}` (what `fatpad rig
/// --json` prints and what the page sends): names and positions in the head's frame.
pub fn parse_landmarks(text: &str) -> Result<Vec<(String, DVec3)>, LandmarksProblem> {
    let v: Value = serde_json::from_str(text).map_err(|_| LandmarksProblem::NotJson)?;
    let list = v.get("landmarks").and_then(Value::as_array).ok_or(LandmarksProblem::Shape)?;
    list.iter()
        .enumerate()
        .map(|(i, l)| {
            let name = l
                .get("name")
                .and_then(Value::as_str)
                .ok_or_else(|| LandmarksProblem::Landmark(format!("landmark {i}: no name")))?;
            let p = l
                .get("position")
                .and_then(Value::as_array)
                .filter(|a| a.len() == 3)
                .and_then(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
                .filter(|p| p.iter().all(|x| x.is_finite()))
                .ok_or_else(|| {
                    LandmarksProblem::Landmark(format!(
                        "landmark `{name}`: position must be [x, y, z] finite numbers"
                    ))
                })?;
            Ok((name.to_string(), DVec3::new(p[0], p[1], p[2])))
        })
        .collect()
}

/// Forwards the core's progress to the caller's callback, remembering a cancel. The
/// core hears `Break` from then on, and stops at that step with its own `Cancelled`
/// (made [`RigError::Cancelled`] here).
struct Reporter<'a> {
    callback: &'a mut dyn FnMut(Progress) -> Flow,
    cancelled: bool,
}

impl Reporter<'_> {
    fn report(&mut self, stage: RigStage, done: usize, total: usize) -> ControlFlow<()> {
        if !self.cancelled && (self.callback)(Progress { stage, done, total: total.max(1) }) == Flow::Cancel {
            self.cancelled = true;
        }
        if self.cancelled {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }

    fn check(&self) -> Result<(), RigError> {
        if self.cancelled {
            Err(RigError::Cancelled)
        } else {
            Ok(())
        }
    }
}

/// Registers the template onto the head (`fatpad_core::register`: the head's frame,
/// then non-rigid ICP), from the user's landmarks if given. Free template vertices:
/// one ring round every opening and the neck cut.
fn register_head(
    template: &TemplateRig,
    head: &TriMesh,
    landmarks: Option<&[(String, DVec3)]>,
    reporter: &mut Reporter<'_>,
) -> Result<Fit, RigError> {
    let free = vertices_near_boundary(template.mesh(), 1);
    let given: Option<Vec<Landmark>> = landmarks.map(|l| {
        l.iter().map(|(name, position)| Landmark { name: name.clone(), position: *position }).collect()
    });
    let r = register_with(
        template.mesh(),
        &template.landmarks,
        &free,
        head,
        given.as_deref(),
        &RegisterParams::default(),
        &mut |stage, f| reporter.report(RigStage::Register(stage), (f.clamp(0.0, 1.0) * 100.0) as usize, 100),
    )
    .map_err(|e| match e {
        RegisterError::Cancelled => RigError::Cancelled,
        e => e.into(),
    })?;
    Ok(Fit {
        deformed: r.deformed,
        to_template: r.frame.to_template,
        residual_rms_m: r.residual_rms_m,
        residual_max_m: r.residual_max_m,
        landmarks: r.landmarks.into_iter().map(|l| (l.name, l.position)).collect(),
    })
}

/// The transfer's settings: the core's defaults, with a head vertex joining a pad where
/// the template's pad indicator (interpolated at its correspondence) is at least ½, the
/// level at which pad areas are compared (`fatpad_core::transfer::pad_area_jaccard`): the
/// head's pad border then lies, on average, where the template's ½-level is, whatever
/// the head's density. The core's default, ¾, keeps a refinement of the template's
/// triangles to exactly the template's pad triangles, but moves the border of a pad on
/// any other head inward by a quarter of a template edge plus up to half a head edge:
/// the narrow pads (nostrils, lateral orbital, central forehead) on the 3k isotropic
/// remesh measured 0.80–0.85 Jaccard with it, 0.865 or more with ½ (docs/transfer.md).
pub fn transfer_params() -> TransferParams {
    TransferParams { membership: 0.5, ..TransferParams::default() }
}

/// Everything [`rig_head`] did, for the report and the file.
pub struct RigResult {
    /// The rig in the file's frame.
    pub rig: Rig,
    /// The transfer.
    pub transfer: Transfer,
    /// The fit.
    pub fit: Fit,
    /// Units per render vertex, file frame.
    pub render_units: Vec<(String, Vec<DVec3>)>,
}

/// Rigs a head (already read) with a template: register, transfer, bake in the
/// template's frame, map back. `landmarks` (the head's frame) replace the automatic
/// ones. `progress` hears every step of the core and may cancel.
pub fn rig_head(
    template: &TemplateRig,
    head: &ImportedMesh,
    landmarks: Option<&[(String, DVec3)]>,
    progress: &mut dyn FnMut(Progress) -> Flow,
) -> Result<RigResult, RigError> {
    let mut reporter = Reporter { callback: progress, cancelled: false };
    let user = &head.welded.mesh;
    let _ = reporter.report(RigStage::Register(fatpad_core::register::RegisterStage::Frame), 0, 1);
    reporter.check()?;
    let fit = register_head(template, user, landmarks, &mut reporter)?;
    reporter.check()?;
    let _ = reporter.report(RigStage::Transfer, 0, 1);
    reporter.check()?;
    let to_t = fit.to_template;
    let user_t =
        TriMesh::new(user.positions.iter().map(|&p| to_t.apply(p)).collect(), user.triangles.clone());
    let deformed_t: Vec<DVec3> = fit.deformed.iter().map(|&p| to_t.apply(p)).collect();
    let t = TemplateFace { mesh: template.mesh(), pads: &template.pads, units: &template.units };
    let tr = transfer_with(&t, &deformed_t, &user_t, &transfer_params(), &mut |done, total| {
        reporter.report(RigStage::Transfer, done, total)
    })
    .map_err(|e| match e {
        TransferError::Cancelled => RigError::Cancelled,
        e => e.into(),
    })?;
    reporter.check()?;
    let params = tr.bake_params(&BakeParams::default());
    let rig_t = bake_with(&user_t, &tr.pads, &params, &mut |stage, done, total| {
        reporter.report(RigStage::Bake(stage), done, total)
    })
    .map_err(|e| match e {
        fatpad_core::rig::RigError::Cancelled => RigError::Cancelled,
        e => e.into(),
    })?;
    reporter.check()?;
    let _ = reporter.report(RigStage::MapBack, 0, 1);
    reporter.check()?;
    let back = to_t.inverse();
    let rig = map_rig(rig_t, &back, user.positions.clone())?;
    let welded_of_render: Vec<usize> = head
        .render
        .file_vertex
        .iter()
        .map(|&f| head.welded.original_to_welded[f as usize] as usize)
        .collect();
    let render_units = tr
        .units
        .iter()
        .map(|(name, per_welded)| {
            (name.clone(), welded_of_render.iter().map(|&w| back.apply_vector(per_welded[w])).collect())
        })
        .collect();
    let _ = reporter.report(RigStage::MapBack, 1, 1);
    Ok(RigResult { rig, transfer: tr, fit, render_units })
}

/// The file's frame as the report and the rig file give it: `to_template` (the
/// similarity: `scale`, `rotation` column-major, `translation`) and the frame named
/// ([`FileFrame::to_json`]: `units`, `metres_per_unit`, `up`, `front`, `up_axis`,
/// `front_axis`).
fn frame_json(s: &Similarity) -> Value {
    let mut frame = FileFrame::of(s).to_json();
    frame["to_template"] = json!({
        "scale": s.scale, "rotation": s.rotation.to_cols_array(), "translation": s.translation.to_array()
    });
    frame
}

/// The report of a rig as one JSON object (what `fatpad rig --json` prints, less
/// `bytes`): `input`, `output` and `seconds` are the caller's (file names, its clock).
pub fn report_json(
    input: &str,
    mesh: &str,
    output: &str,
    head: &ImportedMesh,
    r: &RigResult,
    seconds: f64,
) -> Value {
    let s = &r.fit.to_template;
    let pads: Vec<Value> = r
        .transfer
        .pad_report
        .iter()
        .map(|p| {
            json!({
                "name": p.name, "vertices": p.vertices, "template_vertices": p.template_vertices,
                "dropped": p.dropped, "movable": p.movable, "template_movable": p.template_movable,
                "fused": p.fused, "tiny": p.vertices < TINY_PAD,
            })
        })
        .collect();
    let handles: Vec<Value> = r
        .transfer
        .handle_report
        .iter()
        .map(|h| {
            json!({"name": h.name, "vertex": h.point.nearest_vertex(),
                   "point": {"vertices": h.point.corners, "weights": h.point.weights},
                   "position": h.point.at(&r.rig.rest).to_array(),
                   "template_distance_mm": h.distance * 1e3})
        })
        .collect();
    let fused: Vec<&str> =
        r.transfer.pad_report.iter().filter(|p| p.fused).map(|p| p.name.as_str()).collect();
    let openings: Vec<Value> = r
        .transfer
        .openings
        .iter()
        .map(|o| json!({"pads": o.pads, "matched": o.user_loop.is_some(), "user_loop_vertices": o.user_loop.as_ref().map(Vec::len)}))
        .collect();
    json!({
        "input": input,
        "mesh": mesh,
        "output": output,
        "welded_vertices": head.welded.mesh.positions.len(),
        "welded_triangles": head.welded.mesh.triangles.len(),
        "landmarks": r.fit.landmarks.iter().map(|(n, p)| json!({"name": n, "position": p.to_array()})).collect::<Vec<_>>(),
        "frame": frame_json(s),
        "residual_rms_mm": r.fit.residual_rms_m * 1e3,
        "residual_max_mm": r.fit.residual_max_m * 1e3,
        "handles": handles,
        "pads": pads,
        "empty_pads": Vec::<String>::new(),
        "tiny_pads": r.transfer.pad_report.iter().filter(|p| p.vertices < TINY_PAD).map(|p| p.name.clone()).collect::<Vec<_>>(),
        "fused": fused,
        "openings": openings,
        "seconds": seconds,
    })
}

/// `mesh.extras.fatpadTransfer` of a rig file: the landmarks and frame the rig was made
/// from (what `fatpad inspect` lists), the fit's residual, the fused openings, taken from
/// `report` ([`report_json`]).
fn transfer_record(report: &Value) -> Value {
    json!({
        "template": "hm08 default face",
        "landmarks": report["landmarks"],
        "frame": report["frame"],
        "residual_rms_mm": report["residual_rms_mm"],
        "fused": report["fused"],
    })
}

/// The rig file (`.glb`) of a rigged head, with `mesh.extras.fatpadTransfer`
/// ([`transfer_record`]). A glTF head is written into its own document
/// (`fatpad_gltf::write_rig_document`): every other mesh, node (transforms, hierarchy),
/// material, texture, image, sampler, skin and animation is kept, external buffers and
/// images embedded; the face mesh keeps its material, attributes and its own morph
/// targets, and the transferred units follow them (a unit whose name the mesh already
/// has a target of is not added: the head's own shape is kept). An OBJ head is written
/// alone (its topology, UVs and normals). Either way the units are `KHR_mesh_quantization`
/// normalized i16 morph targets where every offset is within one file unit, and the rest
/// pose is the file's positions bit for bit.
pub fn rig_glb(head: &Head, r: &RigResult, report: &Value) -> Result<Written, RigError> {
    let rigged = RiggedFace::from_imported(&head.mesh, None);
    let alone;
    let (document, mesh) = match &head.document {
        Some((document, mesh)) => (document, *mesh),
        None => {
            alone = fatpad_gltf::rig::face_document(&rigged)?;
            (&alone, 0)
        }
    };
    if let Some((image, uri, why)) = document.unresolved_images().into_iter().next() {
        return Err(RigError::Image { label: head.file.clone(), image, uri, why });
    }
    let own = head.mesh.extras.as_ref().and_then(|e| e.get("targetNames")).and_then(Value::as_array);
    let has = |name: &str| own.is_some_and(|names| names.iter().any(|n| n == name));
    let units = r
        .render_units
        .iter()
        .filter(|(name, _)| !has(name))
        .map(|(name, offsets)| (name.clone(), offsets.clone(), 0.0))
        .collect();
    let edit = MeshEdit {
        mesh,
        targets: TargetEdit::Append(units),
        quantise_targets: true,
        mesh_extras: vec![("fatpadTransfer".into(), transfer_record(report))],
        ..MeshEdit::default()
    };
    Ok(fatpad_gltf::write_rig_document(document, &edit, &rigged, &r.rig)?)
}

/// The similarity from a rig's file frame to the template's frame, as [`rig_glb`]
/// stores it (`mesh.extras.fatpadTransfer.frame.to_template`); `None` for other rigs.
pub fn stored_frame(extras: Option<&Value>) -> Option<Similarity> {
    fatpad_gltf::rig::stored_to_template(extras)
}

/// The landmarks a rig file was made from (`mesh.extras.fatpadTransfer.landmarks`).
pub fn stored_landmarks(extras: Option<&Value>) -> Option<Vec<(String, DVec3)>> {
    let list = extras?.pointer("/fatpadTransfer/landmarks")?.as_array()?;
    list.iter()
        .map(|l| {
            let p: Vec<f64> = l["position"].as_array()?.iter().map(Value::as_f64).collect::<Option<_>>()?;
            (p.len() == 3)
                .then(|| (l["name"].as_str().unwrap_or("").to_string(), DVec3::new(p[0], p[1], p[2])))
        })
        .collect()
}

/// Landmarks proposed on a head before it is rigged (what the page shows as pins): the
/// head's frame ([`fatpad_core::register::detect_head_frame`]: units and orientation from
/// a similarity fit of the template), and each template landmark carried by that
/// similarity and put on the nearest head vertex.
pub struct Proposal {
    /// The head's frame → the template's frame (+Y up, +Z front, metres).
    pub to_template: Similarity,
    /// (name, position in the head's frame, the head vertex it sits on).
    pub landmarks: Vec<(String, DVec3, u32)>,
}

/// Proposes landmarks on a head (see [`Proposal`]). Errors as the registration's: not a
/// head, no front, too broken.
pub fn propose_landmarks(template: &TemplateRig, head: &TriMesh) -> Result<Proposal, RigError> {
    let frame = fatpad_core::register::detect_head_frame(head, template.mesh(), &RegisterParams::default())?;
    let back = frame.to_template.inverse();
    let used = used_vertices(head);
    let landmarks = template
        .landmarks
        .iter()
        .map(|(name, v)| {
            let p = template.mesh().positions.get(*v as usize).copied().unwrap_or(DVec3::ZERO);
            let want = back.apply(p);
            let best = used
                .iter()
                .copied()
                .min_by(|&a, &b| {
                    (head.positions[a as usize] - want)
                        .length_squared()
                        .total_cmp(&(head.positions[b as usize] - want).length_squared())
                })
                .unwrap_or(0);
            (name.clone(), head.positions.get(best as usize).copied().unwrap_or(want), best)
        })
        .collect();
    Ok(Proposal { to_template: frame.to_template, landmarks })
}

/// The vertices some triangle uses.
fn used_vertices(mesh: &TriMesh) -> Vec<u32> {
    let mut used = vec![false; mesh.positions.len()];
    for t in &mesh.triangles {
        for &v in t {
            if let Some(u) = used.get_mut(v as usize) {
                *u = true;
            }
        }
    }
    (0..mesh.positions.len() as u32).filter(|&v| used[v as usize]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::template::Template;

    const FACE: &[u8] = include_bytes!("../../../public/face.glb");
    const LANDMARKS: &str = include_str!("../../../public/templates/hm08/landmarks.json");

    fn template() -> TemplateRig {
        let t = Template::hm08().expect("built-in template");
        TemplateRig::new(FACE, "face.glb", &t, LANDMARKS).expect("template rig")
    }

    /// The default face moved into centimetres, Z-up: the proposal finds its frame, and
    /// every landmark lands within 3 mm of the template's own landmark vertex.
    #[test]
    fn proposal_on_a_moved_default_face_finds_the_template_landmarks() {
        let t = template();
        let m = t.mesh();
        // template (Y up, metres) → file (Z up, centimetres, shifted)
        let file = |p: DVec3| DVec3::new(p.x, -p.z, p.y) * 100.0 + DVec3::new(3.0, 1.0, -2.0);
        let head = TriMesh::new(m.positions.iter().map(|&p| file(p)).collect(), m.triangles.clone());
        let p = propose_landmarks(&t, &head).expect("a head");
        assert_eq!(p.landmarks.len(), t.landmarks.len());
        assert!((p.to_template.scale - 0.01).abs() < 0.001, "scale {}", p.to_template.scale);
        for ((name, at, _), (_, v)) in p.landmarks.iter().zip(&t.landmarks) {
            let want = file(m.positions[*v as usize]);
            let mm = (*at - want).length() * 10.0;
            assert!(mm < 3.0, "{name}: {mm:.2} mm off");
        }
    }

    /// A flat square is refused at the proposal; a sphere gets a proposal (a frame fits
    /// any blob) but no rig: one typed error, nothing written.
    #[test]
    fn non_heads_are_refused_with_a_typed_error() {
        let t = template();
        let square = TriMesh::new(
            vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y],
            vec![[0, 1, 2], [0, 2, 3]],
        );
        assert!(matches!(propose_landmarks(&t, &square), Err(RigError::Register(_))));
        let ball = fatpad_core::shapes::icosphere(3, 0.1);
        let mut obj = String::new();
        for p in &ball.positions {
            obj.push_str(&format!("v {} {} {}\n", p.x, p.y, p.z));
        }
        for t in &ball.triangles {
            obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
        }
        let ball = fatpad_gltf::read_obj(&obj).expect("an OBJ");
        let r = rig_head(&t, &ball, None, &mut |_| Flow::Continue);
        assert!(
            matches!(r, Err(RigError::Register(_) | RigError::Transfer(_) | RigError::Bake(_))),
            "refused"
        );
    }

    /// Cancelling from the progress callback stops the pipeline with `Cancelled`.
    #[test]
    fn cancel_from_the_callback_stops_the_rig() {
        let t = template();
        let head = fatpad_gltf::read_gltf(FACE, &fatpad_gltf::no_external, fatpad_gltf::MeshSelector::First)
            .expect("face");
        let mut stages = Vec::new();
        let r = rig_head(&t, &head, None, &mut |p| {
            stages.push(p.stage);
            if p.stage == RigStage::Transfer {
                Flow::Cancel
            } else {
                Flow::Continue
            }
        });
        assert!(matches!(r, Err(RigError::Cancelled)), "cancelled");
        assert!(stages.iter().any(|s| matches!(s, RigStage::Register(_))));
        assert!(!stages.iter().any(|s| matches!(s, RigStage::Bake(_))), "stopped before the bake");
    }
}
