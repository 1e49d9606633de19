#!/usr/bin/env node
// Loads a .glb with three.js's GLTFLoader in plain node (npm `three`, no DOM) and checks
// what a web page using it would see. Exit 1 on the first failed check.
//
//   node tests/clients/three-gltf.mjs FILE.glb [--material NAME] [--mesh NAME]
//        [--targets a,b,...] [--animations a,b,...] [--weight NAME=W ...] [--copyright TEXT]
//
// --targets: morph targets present by name (mesh.morphTargetDictionary);
// --animations: clips by name, each played by an AnimationMixer to t = 1 s, where its
//   own target's influence must be 1 and every other 0 (the 0 → 1 → hold clips of a
//   pose library export);
// --weight: a default influence (`mesh.weights`) as loaded.
import { readFileSync } from "node:fs";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

const args = process.argv.slice(2);
const file = args.shift();
const want = { targets: [], animations: [], weights: [] };
while (args.length) {
  const key = args.shift();
  const value = args.shift();
  if (key === "--material") want.material = value;
  else if (key === "--mesh") want.mesh = value;
  else if (key === "--copyright") want.copyright = value;
  else if (key === "--targets") want.targets = value.split(",");
  else if (key === "--animations") want.animations = value.split(",");
  else if (key === "--weight") want.weights.push(value.split("="));
  else {
    console.error(`unknown option ${key}`);
    process.exit(2);
  }
}

function fail(message) {
  console.error(`${file}: FAIL: ${message}`);
  process.exit(1);
}

const bytes = readFileSync(file);
const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
const gltf = await new Promise((resolve, reject) => new GLTFLoader().parse(buffer, "", resolve, reject)).catch(
  (e) => fail(`GLTFLoader: ${e?.message ?? e}`),
);

let mesh = null;
gltf.scene.traverse((o) => {
  if (o.isMesh && !mesh && (!want.mesh || o.name === want.mesh)) mesh = o;
});
if (!mesh) fail(`no mesh${want.mesh ? ` named ${want.mesh}` : ""}`);
const found = [`mesh "${mesh.name}"`, `${mesh.geometry.attributes.position.count} vertices`];
if (want.material) {
  if (mesh.material?.name !== want.material) fail(`material is "${mesh.material?.name}", expected "${want.material}"`);
  found.push(`material "${mesh.material.name}"`);
}
if (want.copyright) {
  const c = gltf.asset?.copyright ?? "";
  if (!c.includes(want.copyright)) fail(`asset.copyright "${c}" lacks "${want.copyright}"`);
  found.push("copyright");
}
const dict = mesh.morphTargetDictionary ?? {};
for (const t of want.targets) {
  if (!(t in dict)) fail(`no morph target "${t}" (has ${Object.keys(dict).length}: ${Object.keys(dict).slice(0, 8).join(", ")}…)`);
}
if (want.targets.length) found.push(`${Object.keys(dict).length} morph targets, ${want.targets.length} checked by name`);
for (const [name, w] of want.weights) {
  const got = mesh.morphTargetInfluences?.[dict[name]];
  if (got === undefined || Math.abs(got - Number(w)) > 1e-6) fail(`weight of "${name}" is ${got}, expected ${w}`);
  found.push(`weight ${name}=${got}`);
}
for (const name of want.animations) {
  const clip = THREE.AnimationClip.findByName(gltf.animations, name);
  if (!clip) fail(`no animation "${name}" (has ${gltf.animations.map((a) => a.name).join(", ")})`);
  const influences = mesh.morphTargetInfluences;
  influences.fill(0);
  const mixer = new THREE.AnimationMixer(gltf.scene);
  mixer.clipAction(clip).play();
  mixer.update(1.0);
  const own = dict[name];
  if (Math.abs(influences[own] - 1) > 1e-6) fail(`animation "${name}" at 1 s: its target's influence is ${influences[own]}`);
  const other = influences.findIndex((v, i) => i !== own && v !== 0);
  if (other >= 0) fail(`animation "${name}" at 1 s moves target ${other} too (${influences[other]})`);
  mixer.stopAllAction();
  mixer.uncacheRoot(gltf.scene);
}
if (want.animations.length) found.push(`${gltf.animations.length} animations, ${want.animations.length} played`);
console.log(`${file}: three.js ${THREE.REVISION}: ${found.join(", ")}`);
