// Forward kinematics of the robot model the host sends (the same chain as
// rt_core::Chain::forward): base origin, then per joint its URDF origin
// (xyz, rpy as Rz(yaw) Ry(pitch) Rx(roll)) and a rotation about its axis.
import * as THREE from 'three';

function originMatrix(o) {
  const [roll, pitch, yaw] = o.rpy_rad;
  const m = new THREE.Matrix4().makeRotationFromEuler(new THREE.Euler(roll, pitch, yaw, 'ZYX'));
  m.setPosition(o.xyz_m[0], o.xyz_m[1], o.xyz_m[2]);
  return m;
}

// Frames of link 0 (base) .. 6 (flange), and the TCP, as THREE.Matrix4 (world).
export function forward(model, q) {
  const frames = [];
  let parent = originMatrix(model.base);
  frames.push(parent.clone());
  for (let i = 0; i < 6; i++) {
    const j = model.joints[i];
    const fixed = parent.clone().multiply(originMatrix(j.origin));
    const axis = new THREE.Vector3(...j.axis).normalize();
    const rot = new THREE.Matrix4().makeRotationAxis(axis, q[i]);
    parent = fixed.multiply(rot);
    frames.push(parent.clone());
  }
  const tcp = parent.clone().multiply(originMatrix(model.tool.tcp));
  return { links: frames, tcp };
}

export function tcpPosition(model, q) {
  const p = new THREE.Vector3().setFromMatrixPosition(forward(model, q).tcp);
  return [p.x, p.y, p.z];
}
