# flyvo effective configuration (camera: {backend: synth})
camera:
  backend: "synth"
  calibration: ""
  fps: 70
  paced: true
  speed: 1
  buffer_count: 4
  scenario: "survey"
  seed: 1
  duration_s: -1
  noise_dn: 0
  motion_blur: false
  drop_every: 0
pipeline:
  frame_slots: 4
  pose_ring: 256
  mapper_slots: 3
  threaded: true
  lossless: false
  flush_period_s: 1
odometry:
  lost_reinit_frames: 35
  lost_reinit_frames_with_reloc: 700
relocalisation:
  vocabulary: ""
  max_keyframes: 200
  max_points_per_keyframe: 300
  descriptors_per_keyframe: 500
  query_features: 1000
  min_keyframe_points: 20
  max_keyframe_reprojection_px: 4
  top_k: 5
  min_bow_score: 0
  ratio_test: 0.8
  max_hamming: 64
  direct_index_level: 1
  min_matches: 15
  min_ransac_inliers: 12
  min_inliers: 30
  min_inlier_ratio: 0.3
  guided_keyframes: 15
  guided_radius_px: 8
  guided_max_hamming: 64
  guided_ratio: 0.9
  ransac_px: 2
  max_rms_px: 1.2
  ransac_iterations: 500
  ransac_confidence: 0.999
  refine_matches: true
  refine_max_move_px: 2
tracker:
  pyramid_levels: 5
  min_inliers: 30
  min_init_points: 50
  max_refined_points: 20
  refine_iterations: 5
  keyframe_distance_ratio: 0.05
  seed_min_depth_ratio: 0.25
  constant_velocity_prior: true
  use_depth_filter: true
  resample_to_pinhole: false
  use_lens_rim: false
  max_converged_per_frame: 100
  max_features: 150
  max_corners: 300
  align:
    max_level: 4
    min_level: 2
    max_iterations: 30
    max_points: 300
    robust_scale: 3
    min_robust_c: 6
  reproject:
    cell_px: 30
    max_candidates_per_cell: 3
    border_px: 8
    max_align_rms: 40
    min_gain: 0.5
    max_gain: 2
    max_failures: 15
  pose:
    iterations: 10
    huber_px: 1.5
    outlier_px: 2.5
  detector:
    cell_px: 25
    threshold: 20
    levels: 3
    min_score: 20
  map:
    max_keyframes: 10
    max_points: 4000
    max_points_per_keyframe: 400
  depth_filter:
    capacity: 2000
    max_search_level: 3
    pixel_noise: 1
    convergence_ratio: 200
    min_converged_inlier_ratio: 0.6
    min_inlier_ratio: 0.2
    zmssd_threshold_per_pixel: 2000
    epipolar_step_px: 0.7
    max_epipolar_length_px: 1000
    min_baseline_ratio: 0.002
    subpixel_iterations: 10
    subpixel_convergence_px: 0.03
    template_reuse_tolerance: 0.01
initializer:
  fast_threshold: 20
  cell_px: 25
  max_corners: 300
  border_px: 12
  klt_window_px: 21
  klt_levels: 3
  klt_iterations: 30
  klt_forward_backward_px: 1
  min_tracks: 50
  min_median_disparity_px: 40
  ransac_threshold_px: 1.5
  ransac_confidence: 0.999
  ransac_iterations: 2000
  homography_ratio: 0.45
  prefer_facing_plane: true
  min_inliers: 40
  min_good_ratio: 0.8
  min_median_parallax_deg: 0.5
  restart_disparity_factor: 2.5
  height_above_ground_m: 0
  map_median_depth: 1
threads:
  camera:
    fifo_priority: 0
    cpu: -1
  tracker:
    fifo_priority: 0
    cpu: -1
  mapper:
    fifo_priority: 0
    cpu: -1
  output:
    fifo_priority: 0
    cpu: -1
outputs:
  trajectory: ""
  perf_csv: ""
  mavlink:
    enabled: false
    address: "127.0.0.1"
    port: 14540
    bind_address: "0.0.0.0"
    bind_port: 0
    system_id: 1
    component_id: 197
    odometry: true
    vision_position_estimate: false
    world_frame: "first_camera"
    T_frd_cam: {translation: [0.03, 0, 0.05], rpy_deg: [0, 0, 90]}
