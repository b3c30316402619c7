# Head stereo camera of the flying humanoid (plausible values, not a measured calibration):
# 640x480, fx = fy = 500 px (~65 deg horizontal FOV), 6 cm baseline, no distortion.
# Conventions: OpenCV. x_r = R x_l + T (m); a side-by-side pair has T = [-baseline, 0, 0].
image_size: [640, 480]
K_left: [[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]]
dist_left: [0.0, 0.0, 0.0, 0.0, 0.0]
K_right: [[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]]
dist_right: [0.0, 0.0, 0.0, 0.0, 0.0]
R: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
T: [-0.06, 0.0, 0.0]
dictionary: DICT_4X4_50
marker_size: 0.10
