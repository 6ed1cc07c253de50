# Vector retargeting onto the ORCA v1 right hand (the digital twin's hand), in dex-retargeting's
# config schema. Origin: the palm body (its origin is the wrist joint) for every vector; tasks:
# the five fingertip sites the twin adds (S_thtip ... S_lftip, dexforge_assets::orca::TIPS) and
# the five middle links, whose origins are the thumb's pip joint and the fingers' pip joints
# (human thumb MCP and finger PIPs); human keypoints in MediaPipe/OpenPose order. Only the 16
# finger joints are fitted: the wrist joint stays at zero, the wrist's motion drives the arm.
#
# `wrist_to_robot` is dexforge's key (dex-retargeting has none): the human wrist frame's axes
# (x palm normal, y thumb side, z along the fingers; see the retarget crate's `wrist` module)
# written in the hand's base frame (body `right_tower`), whose fingers point +z, palm normal +y
# and thumb side -x. The numbers are the wrist frame that the hand's own palm, index and middle
# knuckles (right_palm, right_index_mp, right_middle_mp) make at its zero pose: a turn of 85.9
# degrees about the fingers' axis (z), not 90, because the line from the palm's origin to the
# middle knuckle is not square to the index knuckle's offset.
retargeting:
  type: vector
  urdf_path: null
  target_joint_names: [right_thumb_mcp, right_thumb_abd, right_thumb_pip, right_thumb_dip, right_index_abd, right_index_mcp, right_index_pip, right_middle_abd, right_middle_mcp, right_middle_pip, right_ring_abd, right_ring_mcp, right_ring_pip, right_pinky_abd, right_pinky_mcp, right_pinky_pip]
  target_origin_link_names: [right_palm, right_palm, right_palm, right_palm, right_palm, right_palm, right_palm, right_palm, right_palm, right_palm]
  target_task_link_names: [S_thtip, S_fftip, S_mftip, S_rftip, S_lftip, right_thumb_ip, right_index_ip, right_middle_ip, right_ring_ip, right_pinky_ip]
  target_link_human_indices: [[0, 0, 0, 0, 0, 0, 0, 0, 0, 0], [4, 8, 12, 16, 20, 2, 6, 10, 14, 18]]
  scaling_factor: 0.8
  low_pass_alpha: 0.2
  huber_delta: 0.02
  normal_delta: 0.004
  wrist_to_robot: [[0.0720973350388827, -0.997397600899607, 0], [0.997397600899607, 0.0720973350388827, 0], [0, 0, 1]]
