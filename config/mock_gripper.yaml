# Defaults of the mock gripper node (ros2 run scope_ros mock_gripper --ros-args --params-file ...).
mock_gripper:
  ros__parameters:
    initial_shape: QSW        # benchmark shape the cable starts in
    initial_placement: start  # start (mirrored in y), target (+0.1 m in x) or none
    initial_points: [0.0]     # flat x0, y0, x1, y1, ... (m); [0.0] = use initial_shape
    num_points: 20            # nodes of the benchmark shape
    dimension: 2              # 2: planar cable at plane_z; 3: a cable in space
    max_speed: 0.2            # m/s, per gripper
    publish_rate: 20.0        # Hz of the simulation and of current_shape
    frame_id: world
    plane_z: 0.0              # m
    cable_model: ideal        # ideal (takes the planned shape), elastic_rod, mujoco or mujoco_air (3D, hanging)
    stretch_stiffness: 4849.1 # elastic rod: K_s * l_s (N), the baseline's
    bend_stiffness: 0.0447    # elastic rod and mujoco: EI (N m^2), the baseline's
    rod_subdivisions: 3       # elastic rod and mujoco: links per cable segment
    table: false              # mujoco: on a table with gravity and friction (false: planar)
    friction: 0.5             # mujoco on the table: sliding friction coefficient
    linear_density: 0.1       # mujoco: kg/m
    radius: 0.005             # mujoco: m
    damping: 0.03             # mujoco: bending damping (s)
    shape_noise: 0.0          # m: tracker noise on each published coordinate; 0 = none
    noise_seed: 0             # the noise's seed; 0 = a fresh one each start
    workspace: [-10.0, 10.0, -10.0, 10.0]  # xmin, xmax, ymin, ymax (m) the grippers reach
