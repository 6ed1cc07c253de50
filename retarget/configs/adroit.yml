# Vector retargeting onto the Adroit hand (dexforge), in dex-retargeting's config schema.
# Origin: the palm body for every vector; tasks: the five fingertip sites and the five middle
# phalanges; human keypoints in MediaPipe/OpenPose order. The Adroit hand is Shadow-sized,
# about 1.2x a human hand.
retargeting:
  type: vector
  urdf_path: null
  target_joint_names: null
  target_origin_link_names: [palm, palm, palm, palm, palm, palm, palm, palm, palm, palm]
  target_task_link_names: [S_thtip, S_fftip, S_mftip, S_rftip, S_lftip, thmiddle, ffmiddle, mfmiddle, rfmiddle, lfmiddle]
  target_link_human_indices: [[0, 0, 0, 0, 0, 0, 0, 0, 0, 0], [4, 8, 12, 16, 20, 2, 6, 10, 14, 18]]
  scaling_factor: 1.2
  low_pass_alpha: 0.2
  huber_delta: 0.02
  normal_delta: 0.004
