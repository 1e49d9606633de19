//! fatpad-core: the pure geometry of Fat Pad cages (Colas et al., "Fat Pad Cages
//! for Facial Posing").
//!
//! Conventions, once for the whole crate: +Y up, +Z towards the viewer (the face
//! looks down +Z), metres, f64 for computation, counter-clockwise front faces,
//! outward cage normals, radians.
//!
//! This crate does no I/O, reads no clock, spawns no thread and knows no platform:
//! the same code runs natively and in WebAssembly.

pub mod arkit;
pub mod attenuation;
pub mod cage;
pub mod combinations;
pub mod deformer;
pub mod fit;
pub mod geodesic;
pub mod green;
pub mod hausdorff;
pub mod mesh;
pub mod register;
pub mod remesh;
pub mod rig;
pub mod rng;
pub mod shapes;
pub mod study;
pub mod subdivide;
pub mod transfer;

pub use glam::DVec3;
pub use mesh::{weld_by_position, MeshError, MeshWarning, Topology, TriMesh, WeldedMesh};
