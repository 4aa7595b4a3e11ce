// The SMPL kinematic tree the avatar (public/avatar/body.glb, 24 SMPL-named joints) and
// the model's pose output use. Facts from the SMPL model layout (reference.md); no SMPL
// data ships with the app.
import { JOINTS } from '../../../generated/layout';

/** The joints in the core's order (its layout's `joints`). */
export const SMPL_JOINTS = JOINTS;
export type SmplJoint = (typeof SMPL_JOINTS)[number];

/** Parent of each joint (index into SMPL_JOINTS); -1 for the root. */
export const SMPL_PARENTS: readonly number[] = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21];
