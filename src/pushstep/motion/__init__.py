"""Reference motions: clip format and kinematics (clip), generated push recovery (lipm, ik, synth),
dataset check (check), BVH import/export (bvh), rendering (render, figures), CLI (cli)."""
