# Parameters of the sngnn_estimator node (all of them, at their defaults).
# Use:  estimator --ros-args --params-file config/estimator.yaml
#       (or launch/estimator.launch.py, which loads the installed copy).
# Doubles must be written with a decimal point (5.0, not 5): ROS rejects an
# integer for a double parameter. See docs/node.md for every parameter.
sngnn_estimator:
  ros__parameters:
    # --- read at start-up only -------------------------------------------
    model_path: ""            # '' = the shipped model (share/sngnn_ros/models/sngnn_gat.pt) or $SNGNN_MODEL
    frame_id: ""              # older name of global_frame (used when global_frame is "")
    threads: 0                # threads scoring chunks of poses in parallel; 0 = one per core, at most 4
    autostart: true           # configure + activate at start-up; false: wait for a lifecycle manager
    inference_process: true   # run the network in a worker process of its own (false: in this process)
    executor: "single_threaded" # rclpy executor: single_threaded (cheapest per message) | multi_threaded
    # --- map --------------------------------------------------------------
    rate_hz: 5.0              # maximum costmap rate [Hz]; a map is made only when inputs changed
    max_input_age_s: 2.0      # ignore people/robot_pose older than this [s] (room, objects never age); 0 = no limit
    grid_mode: "auto"         # auto: room while the room's grid has <= room_grid_max_cells, else robot | robot: centred on the robot | fixed: corner at fixed_origin_x/y | map: geometry of the `map` topic | room: the room's bounding box
    room_grid_max_cells: 65536  # grid_mode auto: the largest room grid used instead of the window (a 12.8 m square at 0.05 m); 0 = always the window
    grid_width_m: 8.0         # [m]
    grid_height_m: 8.0        # [m]
    resolution: 0.05          # [m/cell] (Nav2's default)
    fixed_origin_x: 0.0       # grid_mode fixed: corner of cell (0, 0) [m]
    fixed_origin_y: 0.0
    heading_mode: "robot"     # robot: robot's yaw at every cell | min | mean over n_headings yaws
    n_headings: 8
    max_cost: 99              # highest social cost published; 99 = never Nav2-lethal, 100 allows lethal
    cost_exponent: 1.0        # cost = 100 * s ** cost_exponent (docs/navigation.md)
    cost_shape: "disturbing"  # s = the chance a SocNav1 rater calls the pose disturbing (disturbing) | 1 - compliance (power)
    outside_room_cost: -1     # -1 unknown, 0 free, 100 lethal (cells outside the room polygon)
    # --- interactions -------------------------------------------------------
    infer_interactions: true  # infer from geometry when no `interactions` message is in use
    interaction_hh_distance: 3.0   # [m] two people closer than this, facing each other
    interaction_ho_distance: 2.0   # [m] a person this close to an object, facing it
    interaction_facing_deg: 30.0   # [deg] half-angle of the facing cone
    # --- inference ----------------------------------------------------------
    evaluation: "adaptive"    # adaptive: network where the map varies, interpolated elsewhere | exact: every cell
    adaptive_tolerance: 2.0   # [cost units] adaptive: deviation from linear interpolated instead of refined
    chunk: 1024               # most candidate poses per inference pass (bounds memory; scenes with many nodes use fewer)
    # --- limits (docs/node.md, "Limits") -------------------------------------
    relevance_radius_m: 6.0   # leave out people/objects farther than this from the grid [m]; 0 = keep all
    max_people: 200           # most people per scene (the nearest to the grid centre kept); 0 = no limit
    max_objects: 50           # most objects per scene (the nearest kept); 0 = no limit
    max_room_vertices: 2000   # a room with more corners is refused (a room from the map is cut to this many); 0 = no limit
    room_corners: 20          # straight sides merged; past 20 corners (SocNav1's most) steps within room_tolerance_m removed, then cut to 20; 0 = as given
    room_polygon: ""          # the room in global_frame without a room topic, '[[x, y], ...]' (Nav2's footprint syntax); '' = wait for the topic
    room_tolerance_m: 0.1     # [m] a room over room_corners loses corners this close to their neighbours' line
    room_clip_m: 12.0         # [m] a room larger than SocNav1's (16.5 m) reaches the network as this square around the robot; 0 = whole
    nearest_people: 20        # each pose is scored with its nearest 20 people (SocNav1's most); 0 = all
    nearest_objects: 9        # each pose is scored with its nearest 9 objects (SocNav1's most); 0 = all
    max_service_poses: 20000  # most poses in one get_compliance request (more: refused at once)
    # --- the room from the building map (docs/rooms.md "Rooms from the robot's map") ---
    room_source: "topic"      # topic: room_polygon, replaced by `room` messages | map: the room the robot is in, from map_topic
    map_topic: "map"          # nav_msgs/OccupancyGrid, transient local (map_server); also grid_mode map's
    map_subscribe_updates: false  # room_source map: also apply map_msgs/OccupancyGridUpdate on <map_topic>_updates (StaticLayer's subscribe_to_updates)
    room_door_width_m: 1.2    # [m] room_source map: passages up to this wide are doorways
    room_wall_gap_m: 3.5      # [m] room_source map: a gap up to this wide in one straight wall separates rooms
    room_window_m: 34.0       # [m] room_source map: side of the square around the robot searched (bounds the work)
    # --- robot integration (docs/node.md "Frames", "Inputs"; docs/nav2.md) ---
    global_frame: ""          # frame of the costmap; inputs in other frames go through tf2; '' = the first input's frame
    robot_base_frame: "base_link"  # robot_pose_source tf: global_frame -> robot_base_frame
    transform_tolerance: 0.3  # [s] use the latest transform when the stamped one is missing and this close
    robot_pose_source: "pose_stamped"  # pose_stamped (robot_pose) | pose_with_covariance (amcl_pose) | odometry (odom) | tf
    people_type: "pose_array" # pose_array (people) | people_msgs (/people) | hri (/humans/persons/tracked) | detection3d (detections)
    objects_type: "pose_array" # pose_array (objects) | detection3d (object_detections)
    track_timeout_s: 1.0      # [s] tracked people/objects not updated for this long leave the scene
    people_classes: "person"  # detection3d people: class ids kept, comma-separated; '' = all
    objects_classes: ""       # detection3d objects: class ids kept, comma-separated; '' = all
    detection_min_score: 0.5  # detection3d: lowest hypothesis score kept
    people_min_reliability: 0.0  # people_msgs: lowest reliability kept
    people_yaw_from_z: false  # people_msgs: the yaw [rad] is in position.z (some simulators)
    objects_yaw_from_box: true # detection3d objects: the box orientation is the yaw
    markers: false            # publish social_markers (MarkerArray) with each map
    # --- walking people (docs/node.md "Walking people") ---
    motion_horizon_s: 1.2     # [s] walking people also cost where they will be this far ahead; 0 = off
    motion_steps: 1           # predicted person nodes per walking person over the horizon
    motion_min_speed: 0.2     # [m/s] slower people are standing (scored as without velocity)
