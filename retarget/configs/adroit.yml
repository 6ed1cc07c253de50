# Vector retargeting onto the Adroit hand (dexforge), in dex-retargeting's config schema.
# Origin: the palm body for every vector; tasks: the five fingertip sites and the five middle
# phalanges; human keypoints in MediaPipe/OpenPose order. The Adroit hand is Shadow-sized,
# about 1.2x a human hand.
#
# `wrist_to_robot` is dexforge's key (dex-retargeting has none): the human wrist frame's axes
# (x palm normal, y thumb side, z along the fingers; see the retarget crate's `wrist` module)
# written in the Adroit hand's base frame (the `wrist` body before its joint), whose fingers
# point +z, thumb side +x and palm normal -y. The numbers are the wrist frame that the hand's
# own palm, ffknuckle and mfknuckle make at its zero pose: a -90 degree turn about z, tilted by
# 6.3 degrees about the palm normal because the middle knuckle sits 11 mm to the thumb side of
# the palm's axis.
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
  wrist_to_robot: [[0, 0.993883734674, 0.110431526075], [-1, 0, 0], [0, -0.110431526075, 0.993883734674]]
