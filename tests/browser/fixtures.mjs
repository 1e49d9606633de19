// Test models written by the tests themselves: a head-sized, asymmetric blob (so that orbiting
// visibly changes the image even with view-attached lights) and files that must fail to load.
import { writeFileSync } from "node:fs";
import { join } from "node:path";

/** An icosphere subdivided `levels` times: { positions: [[x,y,z]], triangles: [[a,b,c]] } (CCW outward). */
function icosphere(levels) {
  const t = (1 + Math.sqrt(5)) / 2;
  let positions = [
    [-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
    [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1],
  ].map(normalize);
  let triangles = [
    [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
    [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
    [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
  ];
  for (let l = 0; l < levels; l++) {
    const cache = new Map();
    const mid = (a, b) => {
      const key = a < b ? `${a},${b}` : `${b},${a}`;
      if (!cache.has(key)) {
        const p = positions[a], q = positions[b];
        positions.push(normalize([(p[0] + q[0]) / 2, (p[1] + q[1]) / 2, (p[2] + q[2]) / 2]));
        cache.set(key, positions.length - 1);
      }
      return cache.get(key);
    };
    triangles = triangles.flatMap(([a, b, c]) => {
      const ab = mid(a, b), bc = mid(b, c), ca = mid(c, a);
      return [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]];
    });
  }
  return { positions, triangles };
}

function normalize([x, y, z]) {
  const l = Math.hypot(x, y, z);
  return [x / l, y / l, z / l];
}

/** A head-sized ellipsoid (metres, +Y up, facing +Z) with a nose bump on its front. */
export function blobHead() {
  const { positions, triangles } = icosphere(4);
  const moved = positions.map(([x, y, z]) => {
    // Nose: a Gaussian bump around the front direction, a little below the middle.
    const d2 = x * x + (y + 0.1) ** 2 + (z - 1) ** 2;
    const r = 1 + 0.35 * Math.exp(-d2 / 0.02);
    return [x * r * 0.075, y * r * 0.1 + 1.6, z * r * 0.09];
  });
  return { positions: moved, triangles };
}

/** A self-contained .glb with one mesh: float positions, u32 indices. */
export function glb({ positions, triangles }) {
  const pos = Buffer.alloc(positions.length * 12);
  positions.forEach((p, i) => p.forEach((c, k) => pos.writeFloatLE(c, i * 12 + k * 4)));
  const idx = Buffer.alloc(triangles.length * 12);
  triangles.forEach((t, i) => t.forEach((v, k) => idx.writeUInt32LE(v, i * 12 + k * 4)));
  const min = [0, 1, 2].map((k) => Math.min(...positions.map((p) => p[k])));
  const max = [0, 1, 2].map((k) => Math.max(...positions.map((p) => p[k])));
  const json = {
    asset: { version: "2.0", generator: "fatpad tests/browser/fixtures.mjs" },
    scene: 0,
    scenes: [{ nodes: [0] }],
    nodes: [{ mesh: 0, name: "blob" }],
    meshes: [{ primitives: [{ attributes: { POSITION: 0 }, indices: 1 }] }],
    buffers: [{ byteLength: pos.length + idx.length }],
    bufferViews: [
      { buffer: 0, byteOffset: 0, byteLength: pos.length, target: 34962 },
      { buffer: 0, byteOffset: pos.length, byteLength: idx.length, target: 34963 },
    ],
    accessors: [
      { bufferView: 0, componentType: 5126, count: positions.length, type: "VEC3", min, max },
      { bufferView: 1, componentType: 5125, count: triangles.length * 3, type: "SCALAR" },
    ],
  };
  let jsonBuf = Buffer.from(JSON.stringify(json));
  jsonBuf = Buffer.concat([jsonBuf, Buffer.alloc((4 - (jsonBuf.length % 4)) % 4, 0x20)]);
  const bin = Buffer.concat([pos, idx]);
  const header = Buffer.alloc(12);
  header.write("glTF", 0, "latin1");
  header.writeUInt32LE(2, 4);
  header.writeUInt32LE(12 + 8 + jsonBuf.length + 8 + bin.length, 8);
  const chunk = (type, data) => {
    const h = Buffer.alloc(8);
    h.writeUInt32LE(data.length, 0);
    h.write(type, 4, "latin1");
    return Buffer.concat([h, data]);
  };
  return Buffer.concat([header, chunk("JSON", jsonBuf), chunk("BIN\0", bin)]);
}

/** Writes the fixtures into `dir` and returns their file names. */
export function writeFixtures(dir) {
  writeFileSync(join(dir, "blob.glb"), glb(blobHead()));
  // Looks like a glb for 12 bytes, then garbage: must produce a readable error, not a crash.
  const broken = Buffer.concat([Buffer.from("glTF"), Buffer.from([2, 0, 0, 0, 99, 0, 0, 0]), Buffer.from("<b>not a mesh</b>")]);
  writeFileSync(join(dir, "broken.glb"), broken);
  return { blob: "blob.glb", broken: "broken.glb" };
}
