//! The 21-keypoint hand layout: the MediaPipe/OpenPose order (wrist, then four joints per
//! finger from thumb to little finger), the fingers, and the MANO order's conversion.

/// Number of hand keypoints in the MediaPipe/OpenPose convention.
pub const NUM_KEYPOINTS: usize = 21;

/// The wrist keypoint.
pub const WRIST: usize = 0;

/// Fingers, thumb first, in keypoint order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Finger {
    /// Keypoints 1-4 (CMC, MCP, IP, tip).
    Thumb,
    /// Keypoints 5-8 (MCP, PIP, DIP, tip).
    Index,
    /// Keypoints 9-12.
    Middle,
    /// Keypoints 13-16.
    Ring,
    /// Keypoints 17-20.
    Little,
}

/// Keypoint index of joint `j` (0 = base, 3 = tip) of `finger`, MediaPipe/OpenPose order.
pub fn keypoint_index(finger: Finger, j: usize) -> usize {
    1 + 4 * finger as usize + j.min(3)
}

/// For each OpenPose keypoint, the MANO joint index it comes from (MANO's 16 joints plus
/// five fingertips appended as 16-20).
pub const MANO_TO_OPENPOSE: [usize; NUM_KEYPOINTS] = [
    0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20,
];

/// Reorders 21 keypoints from MANO joint order into MediaPipe/OpenPose order.
pub fn mano_to_openpose<T: Copy>(mano: &[T; NUM_KEYPOINTS]) -> [T; NUM_KEYPOINTS] {
    std::array::from_fn(|i| mano[MANO_TO_OPENPOSE[i]])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fingertips_are_every_fourth_keypoint() {
        let tips: Vec<_> = [
            Finger::Thumb,
            Finger::Index,
            Finger::Middle,
            Finger::Ring,
            Finger::Little,
        ]
        .iter()
        .map(|f| keypoint_index(*f, 3))
        .collect();
        assert_eq!(tips, [4, 8, 12, 16, 20]);
    }

    #[test]
    fn mano_reorder_is_a_permutation_with_tips_last_in_mano() {
        let mut seen = [false; NUM_KEYPOINTS];
        for &i in &MANO_TO_OPENPOSE {
            assert!(!seen[i]);
            seen[i] = true;
        }
        let mano: [usize; 21] = std::array::from_fn(|i| i);
        let op = mano_to_openpose(&mano);
        assert_eq!([op[4], op[8], op[12], op[16], op[20]], [16, 17, 18, 19, 20]);
    }
}
