# Defaults of the SCOPE planner node (ros2 run scope_ros planner --ros-args --params-file ...).
scope_planner:
  ros__parameters:
    num_points: 20          # N: nodes per shape; inputs are resampled to it
    num_steps: 20           # T: shapes per plan, start and target included
    step_duration: 0.5      # s between planned shapes and streamed waypoints
    w_smooth: 1.0           # w1: smoothness weight
    w_guide: 0.1            # w2: guide weight (the paper advises w1 >> w2)
    length_tolerance: 0.01  # m: largest target-length difference accepted
    guide: angle            # SCOPE guide: angle (plans best) or linear (the paper's)
    method: scope           # scope, scope_inextensible, scope_physical, or energy (the baseline)
    rod_subdivisions: 3     # scope_physical: links per cable segment of the planner's rod
    stretch_stiffness: 20000.0  # N: scope_physical's rod in stretch (EA)
    bend_stiffness: 0.0447  # N m^2: scope_physical's rod in bending (EI)
    linear_density: 0.05    # kg/m: scope_physical in space: the cable hangs under its weight
    gravity: [0.0, 0.0, -9.81]  # m/s^2: scope_physical in space: the gravity vector
    max_tension: 5.0        # N: largest force a scope_physical plan may put in the cable
    min_stability: 4.0      # EI/L^3: least stability margin of a scope_physical plan's shapes
    reach_tolerance: 0.005  # m: predicted final error beyond which the status warns
    solver_time_limit: 0.0  # s per plan; 0 = no limit
    planar_tolerance: 0.001 # m: largest distance of any point from the cable's plane
    dimension: 2            # 2: in the cable's plane; 3: in space
    cable_length: 0.0       # m: L; 0 = the first current shape's, then kept
    max_compression: 0.25   # a plan with a shape shorter than (1 - this) L is refused
    max_shape_age: 1.0      # s: a target whose current shape is older is refused; 0 = off
    replan_rate: 0.0        # Hz: closed-loop replanning while a plan streams; 0 = off
    segment_tolerance: 0.001  # m: scope_inextensible plans this close to exact lengths are sent, with a WARN
    servo: true             # scope_physical: correct the final poses from the observed shape
    servo_tolerance: 0.001  # m: mean node distance to the target that counts as reached
    servo_time_limit: 30.0  # s after the last waypoint to settle and servo
    recovery_deviation: 0.005  # m: servoed, still this much beyond the prediction: plan again
    plan_deviation: 0.025   # m: this far from the plan while it runs: stop, plan again from there
