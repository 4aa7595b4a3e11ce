// GLB of the avatar (public/avatar/body.glb) with the recording's pose as one animation:
// a quaternion track per SMPL bone (the avatar's rest frames are the world axes, so the
// pose rotation is the bone's quaternion as it is) and the pelvis position track.
import * as THREE from 'three';
import { GLTFExporter } from 'three/examples/jsm/exporters/GLTFExporter.js';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { SMPL_JOINTS } from '../../viewer/shared/smpl';
import { ROT_LEN, type PoseFrames } from '../shared/pose-frames';

export async function writeAvatarGlb(pose: PoseFrames, avatarUrl: string, name = 'recording'): Promise<Uint8Array> {
  const gltf = await new GLTFLoader().loadAsync(avatarUrl);
  const scene = gltf.scene;
  const bones = new Map<string, THREE.Object3D>();
  scene.traverse((o) => {
    if ((o as THREE.Bone).isBone) bones.set(o.name, o);
  });
  const times = Float32Array.from(pose.timesS, (t) => t - pose.timesS[0]!);
  const tracks: THREE.KeyframeTrack[] = [];
  SMPL_JOINTS.forEach((joint, j) => {
    if (!bones.has(joint)) throw new Error(`${avatarUrl}: no bone ${joint}`);
    const q = new Float32Array(pose.count * 4);
    for (let f = 0; f < pose.count; f++) {
      const s = f * ROT_LEN + j * 4;
      q.set([pose.rotWxyz[s + 1]!, pose.rotWxyz[s + 2]!, pose.rotWxyz[s + 3]!, pose.rotWxyz[s]!], f * 4);
    }
    tracks.push(new THREE.QuaternionKeyframeTrack(`${joint}.quaternion`, times, q));
  });
  tracks.push(new THREE.VectorKeyframeTrack('pelvis.position', times, Float32Array.from(pose.rootM)));
  const clip = new THREE.AnimationClip(name, -1, tracks);
  const out = await new GLTFExporter().parseAsync(scene, { binary: true, animations: [clip] });
  return new Uint8Array(out as ArrayBuffer);
}
